"""Sample placement over modes, the coarse mixture NLL and the maneuver accuracy, on
hand-computed cases."""
from __future__ import annotations

import numpy as np
import pytest

from c2ftp_runtime import DEFAULT_BUNDLE

from c2ftp_runtime.sampling import sample_modes

from .conftest import ROOT

SHIPPED = DEFAULT_BUNDLE


def test_sample_modes_largest_remainders_in_probability_order():
    p = np.array([[0.7, 0.0, 0.3, 0.0, 0.0, 0.0],     # 14 / 6
                  [0.05, 0.05, 0.3, 0.3, 0.2, 0.1],   # exact: 1 1 6 6 4 2, modes by probability
                  [1 / 6] * 6])                       # 3.33 each: the two extra to modes 0, 1
    got = sample_modes(p, 20, "by_probability")
    assert got[0].tolist() == [0] * 14 + [2] * 6
    assert got[1].tolist() == [2] * 6 + [3] * 6 + [4] * 4 + [5] * 2 + [0, 1]
    assert np.bincount(got[2], minlength=6).tolist() == [4, 4, 3, 3, 3, 3]
    # K smaller than the modes: the most probable first, then the next
    assert sample_modes(p, 2, "by_probability").tolist() == [[0, 2], [2, 3], [0, 1]]
    assert sample_modes(p, 3, "top_mode").tolist() == [[0, 0, 0], [2, 2, 2], [0, 0, 0]]
    with pytest.raises(ValueError, match="expected one of"):
        sample_modes(p, 3, "uniform")


def test_predictor_draws_each_sample_from_its_mode():
    from c2ftp_runtime import InputError, Predictor
    from c2ftp_runtime.sampling import sample_bivariate, trajectory_noise
    rng = np.random.default_rng(0)
    b = 6
    t = np.arange(-15, 1) * 0.2
    hist = np.stack([np.zeros((b, 16)), 10.0 * t[None] + rng.normal(0, 0.05, (b, 16))], -1).astype(np.float32)
    hist[:, -1] = 0.0
    nbrs = np.zeros((b, 39, 16, 2), np.float32)
    mask = np.zeros((b, 39), bool)
    p = Predictor(SHIPPED, steps=3, k=20, seed=3, placement="by_probability", noise="independent")
    out = p.predict(hist, nbrs, mask)
    sm = sample_modes(out.mode_probs, 20, "by_probability")
    z = trajectory_noise(3, b, 20, 25)
    for i in range(b):
        for j in (0, 7, 19):
            want = sample_bivariate(out.coarse[i:i + 1, sm[i, j]], z[i:i + 1, j:j + 1])[0, 0]
            assert np.allclose(out.coarse_samples[i, j], want, atol=1e-5)
    top = Predictor(SHIPPED, steps=3, k=20, seed=3, placement="top_mode", noise="independent").predict(hist, nbrs, mask)
    assert np.array_equal(top.coarse_samples[:, 0], out.coarse_samples[:, 0])  # sample 0: the top mode
    mixed = sm != sm[:, :1]  # samples of the targets' other modes differ from top-mode samples
    assert mixed.any() and not np.allclose(top.coarse_samples[mixed], out.coarse_samples[mixed])
    with pytest.raises(InputError, match="placement"):
        Predictor(SHIPPED, placement="all")


def test_mixture_nll_hand_computed():
    from c2ftp.metrics.trajectory import mixture_nll
    n, t = 1, 25
    fut = np.zeros((n, t, 2))
    fut[:, :, 0] = 1.0  # 1 m off in x at every step
    g = np.zeros((n, 2, t, 5))
    g[..., 2] = 1.0  # sigma_x = 1
    g[..., 3] = 2.0  # sigma_y = 2
    g[:, 1, :, 0] = 1.0  # mode 1 sits on the truth
    probs = np.array([[0.25, 0.75]])
    # N(1 | 0, 1) N(0 | 0, 2) and N(1 | 1, 1) N(0 | 0, 2)
    base = 1.0 / (2 * np.pi * 1.0 * 2.0)
    want = -np.log(0.25 * base * np.exp(-0.5) + 0.75 * base)
    assert mixture_nll(g, probs, fut) == pytest.approx([want] * 5, abs=1e-9)
    # correlation: rho 0.5, truth at (1, 2) under a unit-variance... (sx = 1, sy = 2)
    g2 = g[:, :1].copy()
    g2[..., 4] = 0.5
    fut2 = np.zeros((n, t, 2)); fut2[..., 0] = 1.0; fut2[..., 1] = 2.0
    q = (1 + 1 - 2 * 0.5 * 1 * 1) / (1 - 0.25)
    want2 = np.log(2 * np.pi * 2.0 * np.sqrt(0.75)) + q / 2
    assert mixture_nll(g2, np.ones((1, 1)), fut2)[0] == pytest.approx(want2, abs=1e-9)


def test_maneuver_accuracy_from_marginals():
    from c2ftp.metrics.trajectory import maneuver_accuracy
    # modes m = lat * 2 + lon; target 0: lat keep (0.3 + 0.3) beats left 0.4 only by marginal
    probs = np.array([[0.3, 0.3, 0.4, 0.0, 0.0, 0.0],
                      [0.0, 0.0, 0.0, 0.0, 0.1, 0.9]])
    acc = maneuver_accuracy(probs, lat=np.array([0, 2]), lon=np.array([1, 0]))
    assert acc["lat"] == 1.0  # keep (marginal 0.6), right (1.0)
    assert acc["lon"] == 0.0  # normal (0.7) vs label braking; braking (0.9) vs label normal
    assert acc["mode"] == 0.0  # joint argmax: mode 2 (left, normal), mode 5 (right, braking)
    assert acc["lat_recall_keep"] == 1.0 and acc["lat_recall_left"] is None


def test_export_records_placement_and_roads_and_the_runtime_honours_them(tiny_bundle, tmp_path):
    pytest.importorskip("torch")
    from c2ftp_export.bundle import export_bundle
    from c2ftp_runtime import Predictor, load_manifest
    run, _ = tiny_bundle
    export_bundle(run, tmp_path / "b", placement="by_probability", roads="highway and urban")
    m = load_manifest(tmp_path / "b")
    assert m.placement == "by_probability" and m.roads == "highway and urban"
    assert Predictor(tmp_path / "b").placement == "by_probability"
    assert Predictor(tmp_path / "b", placement="top_mode").placement == "top_mode"
    card = (tmp_path / "b" / "MODEL_CARD.md").read_text()
    assert "highway and urban roads" in card and "spread over the modes" in card and "MONA" in card
    with pytest.raises(ValueError, match="placement"):
        export_bundle(run, tmp_path / "c", placement="uniform")
