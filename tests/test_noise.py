"""The K samples' noise: Latin-hypercube stratification within each mode's samples, its
quantile table, the runtime honouring the bundle's choice, and the torch twin."""
from __future__ import annotations

import numpy as np
import pytest

from c2ftp_runtime import DEFAULT_BUNDLE

from c2ftp_runtime.sampling import latin_hypercube, normal_quantile, stratum_table

from .conftest import ROOT

SHIPPED = DEFAULT_BUNDLE
Q_5_6 = 0.9674215661017  # Phi^-1(5/6), from tables
Q_3_4 = 0.6744897501960817  # Phi^-1(3/4)


def test_normal_quantiles_against_tabulated_values():
    assert normal_quantile(0.5) == 0.0
    assert normal_quantile(0.75) == pytest.approx(Q_3_4, abs=1e-10)
    assert normal_quantile(0.975) == pytest.approx(1.959963984540054, abs=1e-10)
    assert normal_quantile(0.025) == pytest.approx(-1.959963984540054, abs=1e-10)
    assert normal_quantile(1e-6) == pytest.approx(-4.753424308822899, abs=1e-9)
    for bad in (0.0, 1.0, -0.1):
        with pytest.raises(ValueError, match="0 < p < 1"):
            normal_quantile(bad)
    t = stratum_table(4)
    assert t.shape == (5, 4) and t[1, 0] == 0.0 and t[2, :2].tolist() == pytest.approx([-Q_3_4, Q_3_4])
    assert np.all(t[3, 3:] == 0) and t[3, :3] == pytest.approx([-Q_5_6, 0.0, Q_5_6])


def test_latin_hypercube_by_hand_within_each_mode_group():
    z = np.zeros((2, 6, 2), np.float32)
    z[0, :, 0] = [0.1, 0.6, -0.5, 1.3, -0.7, -0.6]
    z[0, :, 1] = [-1.0, 2.0, 0.5, -0.2, 0.3, 9.0]
    z[1, :, 0] = [0.9, -0.7, -0.4, -1.0, -0.1, 0.2]
    modes = np.array([[0, 0, 0, 1, 1, 2],      # groups of 3, 2, 1
                      [5, 5, 1, 1, 1, 1]])     # groups of 2, 4 (not sorted by mode index)
    out = latin_hypercube(z, modes)
    # row 0, axis 0: group {0.1, 0.6, -0.5} -> ranks 1, 2, 0; {1.3, -0.7} -> 1, 0; {-0.6} alone
    assert out[0, :, 0] == pytest.approx([0.0, Q_5_6, -Q_5_6, Q_3_4, -Q_3_4, 0.0], abs=1e-6)
    # axis 1 ranks its own draws: {-1, 2, 0.5} -> 0, 2, 1; {-0.2, 0.3} -> 0, 1
    assert out[0, :, 1] == pytest.approx([-Q_5_6, Q_5_6, 0.0, -Q_3_4, Q_3_4, 0.0], abs=1e-6)
    q4 = [normal_quantile((r + 0.5) / 4) for r in range(4)]
    assert out[1, :, 0] == pytest.approx([Q_3_4, -Q_3_4, q4[1], q4[0], q4[2], q4[3]], abs=1e-6)
    with pytest.raises(ValueError, match="expected"):
        latin_hypercube(z, modes[:, :5])


def test_latin_hypercube_keeps_the_order_of_the_draws_and_covers_the_strata():
    rng = np.random.default_rng(3)
    z = rng.standard_normal((50, 20, 2)).astype(np.float32)
    modes = np.sort(rng.integers(0, 3, (50, 20)), axis=1)
    out = latin_hypercube(z, modes)
    for i in range(50):
        for m in np.unique(modes[i]):
            g = modes[i] == m
            n = int(g.sum())
            for c in range(2):
                assert np.sort(out[i, g, c]) == pytest.approx(stratum_table(20)[n, :n])
                assert np.array_equal(np.argsort(out[i, g, c], kind="stable"), np.argsort(z[i, g, c], kind="stable"))


def test_torch_twin_matches_the_runtime_for_one_group():
    torch = pytest.importorskip("torch")
    from c2ftp.training.objectives import stratify_one_group
    z = np.random.default_rng(0).standard_normal((7, 20, 1, 2)).astype(np.float32)
    got = stratify_one_group(torch.from_numpy(z)).numpy()
    want = latin_hypercube(z[:, :, 0], np.zeros((7, 20), np.int64))[:, :, None]
    np.testing.assert_array_equal(got, want)


def _straight_targets(b=4):
    rng = np.random.default_rng(0)
    t = np.arange(-15, 1) * 0.2
    hist = np.stack([np.zeros((b, 16)), 10.0 * t[None] + rng.normal(0, 0.05, (b, 16))], -1).astype(np.float32)
    hist[:, -1] = 0.0
    return hist, np.zeros((b, 39, 16, 2), np.float32), np.zeros((b, 39), bool)


def test_predictor_samples_sit_on_the_strata_of_their_mode():
    from c2ftp_runtime import InputError, Predictor
    hist, nbrs, mask = _straight_targets()
    p = Predictor(SHIPPED, steps=3, k=20, seed=1, placement="top_mode", noise="latin_hypercube")
    out = p.predict(hist, nbrs, mask)
    for i in range(hist.shape[0]):
        g = out.coarse[i, out.mode[i], 24]  # the top mode's Gaussian at 5 s
        z1 = (out.coarse_samples[i, :, 24, 0] - g[0]) / g[2]  # x = mu_x + sigma_x z1
        assert np.sort(z1) == pytest.approx(stratum_table(20)[20], abs=2e-4)
    indep = Predictor(SHIPPED, steps=3, k=20, seed=1, placement="top_mode", noise="independent").predict(hist, nbrs, mask)
    assert not np.allclose(indep.coarse_samples, out.coarse_samples)
    with pytest.raises(InputError, match="noise"):
        Predictor(SHIPPED, noise="sobol")


def test_export_records_the_noise_and_the_runtime_and_parity_follow_it(tiny_bundle, tmp_path):
    pytest.importorskip("torch")
    from c2ftp_export.bundle import export_bundle
    from c2ftp_export.parity import parity
    from c2ftp_runtime import Predictor, load_manifest

    from .conftest import scene_inputs
    run, _ = tiny_bundle
    export_bundle(run, tmp_path / "b", placement="by_probability", noise="latin_hypercube")
    assert load_manifest(tmp_path / "b").noise == "latin_hypercube"
    assert Predictor(tmp_path / "b").noise == "latin_hypercube"
    assert Predictor(tmp_path / "b", noise="independent").noise == "independent"
    assert "Latin hypercube" in (tmp_path / "b" / "MODEL_CARD.md").read_text()
    rep = parity(run, tmp_path / "b", *scene_inputs(5, seed=2), steps=(3,), k=8)
    assert rep["max_abs_loop_m"] < 1e-3
    with pytest.raises(ValueError, match="noise"):
        export_bundle(run, tmp_path / "c", noise="sobol")
