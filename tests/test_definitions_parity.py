"""What the parity figures MEAN (export/parity.py compare): the largest absolute error, the
largest relative error |a - b| / max(|reference|, 1e-3), and the index of the largest
ABSOLUTE error with both values there; on a case where the max, the mean, a relative error
against the other operand or without the floor, and the worst relative index all differ."""
from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

pytest.importorskip("torch")

from c2ftp_export.parity import REL_FLOOR, compare  # noqa: E402


def test_compare_max_abs_max_rel_and_the_worst_absolute_index():
    ref = np.array([[1.0, 2.0], [0.0002, -4.0]])
    got = np.array([[1.1, 2.0], [0.0012, -4.2]])
    r = compare(ref, got)
    # |errors|: 0.1, 0, 0.001, 0.2 -> the largest 0.2 at [1, 1] (ref -4.0, got -4.2)
    assert r["max_abs"] == pytest.approx(0.2)
    assert r["worst_index"] == [1, 1]
    assert r["ref_at_worst"] == -4.0 and r["got_at_worst"] == pytest.approx(-4.2)
    # relative: 0.1 / 1, 0 / 2, 0.001 / max(0.0002, 0.001) = 1.0, 0.2 / 4 = 0.05 -> 1.0
    assert REL_FLOOR == 1e-3
    assert r["max_rel"] == pytest.approx(0.001 / 1e-3)
    # the wrong definitions on the same input
    assert (0.1 + 0 + 0.001 + 0.2) / 4 != pytest.approx(0.2)               # the mean error
    assert 0.001 / 0.0012 != pytest.approx(1.0)                            # against |got|
    assert 0.001 / (0.0002 + 1e-3) != pytest.approx(1.0)                   # floor added, not a max
    assert 0.001 / 0.0002 != pytest.approx(1.0)                            # no floor
    assert [1, 0] != r["worst_index"]                                      # where the relative error is largest


def test_compare_of_equal_arrays_is_zero_and_shapes_must_match():
    from c2ftp_runtime.errors import InputError
    a = np.arange(6.0).reshape(2, 3)
    r = compare(a, a.copy())
    assert r["max_abs"] == 0.0 and r["max_rel"] == 0.0
    with pytest.raises(InputError, match=r"shape \(3, 2\) != reference \(2, 3\)"):
        compare(a, a.reshape(3, 2))


def test_parity_loop_summary_is_the_worst_taus_max_abs(monkeypatch):
    """Stand-ins for the checkpoint, the bundle's Predictor and the torch loop: the runtime's
    trajectories are off the closed-form loop by 0.1, 0.5 and 0.2 m at tau 3, 10, 15; each
    graph matches exactly. max_abs_loop_m = 0.5 (the worst tau; not the last 0.2, the first
    0.1, the mean 0.267 or the best 0.1)."""
    import torch

    import c2ftp_export.parity as par
    n, k, t = 2, 3, 25
    gauss = torch.zeros(n, 6, t, 5)
    probs = torch.full((n, 6), 1 / 6)
    chi = torch.ones(n, 4)
    off = {3: 0.1, 10: 0.5, 15: 0.2}

    class Coarse:
        def __call__(self, h, nb, m):
            return gauss, None, None

        def mode_probs(self, a, b):
            return probs

    class Denoiser:
        def context(self, h, nb, m):
            return chi

        def eps(self, y, c, beta):
            return torch.zeros_like(y)
    preset = SimpleNamespace(model=SimpleNamespace(eta=0.0, beta_start=1e-4, beta_end=0.05, num_diffusion_steps=50))

    class Session:
        def __init__(self, out):
            self.out = out

        def run(self, feeds):
            return self.out

    rules = []

    class Pred:
        placement, noise = "top_mode", "independent"

        def __init__(self, bundle, steps, k, seed, sideways_mix=None):
            self.steps = steps
            rules.append(sideways_mix)
            self.coarse = Session((gauss.numpy(), probs.numpy()))
            self.context = Session((chi.numpy(),))
            self.estimator = Session((np.zeros((n, k, t, 2), np.float32),))

        def graph_feeds(self, h, nb, m):
            return {}, {}

        def predict(self, h, nb, m):
            return SimpleNamespace(trajectories=np.full((n, k, t, 2), off[self.steps]), mode=np.zeros(n, np.int64))
    monkeypatch.setattr(par.checkpoint, "load_run", lambda run: (Coarse(), Denoiser(), preset))
    monkeypatch.setattr(par, "Predictor", Pred)
    monkeypatch.setattr(par, "draw_samples", lambda *a: np.zeros((n, k, t, 2), np.float32))
    monkeypatch.setattr(par, "closed_form_refine", lambda d, smp, c, tau, *a: torch.zeros(n, k, t, 2))
    hist, nbrs, mask = np.zeros((n, 16, 2), np.float32), np.zeros((n, 39, 16, 2), np.float32), np.zeros((n, 39), bool)
    rep = par.parity("run", "bundle", hist, nbrs, mask, steps=(3, 10, 15), k=k)
    assert {tau: r["max_abs"] for tau, r in rep["loop"].items()} == {"3": pytest.approx(0.1), "10": pytest.approx(0.5),
                                                                      "15": pytest.approx(0.2)}
    assert rep["max_abs_loop_m"] == pytest.approx(0.5)
    assert all(r["modes_agree"] for r in rep["loop"].values())
    assert all(g["max_abs"] == 0.0 for g in rep["graphs"].values())
    # each tau's loop runs with the runtime's sideways rule off (the graphs' loop alone)
    assert len(rules) == 4 and all(r is not None and r.accels_mps2 == () for r in rules[1:])
