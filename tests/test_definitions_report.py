"""What each figure of the evaluation report MEANS (c2ftp/evaluation/report.py: build_report,
add_wta, aggregate_seeds), on inputs whose every figure is known by hand and where each
figure's plausible mix-ups (another model's samples, another horizon, a median for a mean,
std with ddof 1) give other numbers."""
from __future__ import annotations

import math

import numpy as np
import pytest

from c2ftp.evaluation.report import add_wta, aggregate_seeds, build_report

from .test_definitions_metrics import at_distance as along, profile  # minADE (1.4, 2, 2, 2, 1.9), minFDE (0, 2, 2, 2, 0.5)

T = 25


def scene():
    """Two targets (target frame): history at 10 m/s along y ending at the origin; the truth then
    accelerates at 2 m/s^2: y = 10 t + t^2 (t = 0.2, ..., 5 s), x = 0."""
    hist = np.zeros((2, 16, 2))
    hist[..., 1] = 2.0 * np.arange(-15, 1)
    t = 0.2 * np.arange(1, T + 1)
    fut = np.zeros((2, T, 2))
    fut[..., 1] = 10 * t + t ** 2
    return hist, fut




def coarse_mixture(fut):
    """6 modes, unit sigmas: mode 0 (p 0.25) 4 m aside (x), mode 1 (p 0.75) on the truth, the
    rest p 0 and 100 m off. The mixture's mean: 0.25 x 4 = 1 m aside."""
    g = np.zeros((fut.shape[0], 6, T, 5))
    g[..., :2] = fut[:, None] + 100.0
    g[:, 0, :, :2] = fut + (4.0, 0.0)
    g[:, 1, :, :2] = fut
    g[..., 2:4] = 1.0
    probs = np.zeros((fut.shape[0], 6))
    probs[:, 0], probs[:, 1] = 0.25, 0.75
    return g, probs


def test_build_report_every_model_figure_by_hand():
    hist, fut = scene()
    refined = along(fut, profile())
    # coarse samples: target 0 (2.5, 3) m off, target 1 (0.5, 1) m off at every step
    coarse = along(fut, np.array([[2.5, 3.0], [0.5, 1.0]])[:, :, None] * np.ones(T))
    coarse_mean = fut + (0.0, 2.0)
    gauss, probs = coarse_mixture(fut)
    rep = build_report(fut, refined, coarse, coarse_mean, hist, steps=10, k=2, coarse=(gauss, probs),
                       labels=(np.array([0, 2]), np.array([1, 1])))
    m = rep["models"]
    # the refined samples: the profile's figures, per horizon
    assert m["c2ftp"]["minADE"] == pytest.approx([1.4, 2.0, 2.0, 2.0, (1.0 + 3.5 * 20 / 25) / 2], abs=1e-9)
    assert m["c2ftp"]["minFDE"] == pytest.approx([0.0, 2.0, 2.0, 2.0, (1.0 + 0.0) / 2], abs=1e-9)
    # the coarse samples: best (2.5 + 0.5) / 2 at every step; the coarse mean 2 m ahead
    assert m["c2ftp_coarse"]["minADE"] == pytest.approx([(2.5 + 0.5) / 2] * 5)
    assert m["c2ftp_coarse"]["minFDE"] == pytest.approx([(2.5 + 0.5) / 2] * 5)
    assert m["c2ftp_coarse"]["rmse"] == pytest.approx([2.0] * 5)
    assert math.sqrt((2.5 ** 2 + 0.5 ** 2) / 2) != pytest.approx(2.0)  # the first coarse sample's RMSE
    # the mixture's own mean, 1 m aside (the top mode's mean would be 0 m, the coarse mean 2 m)
    assert m["c2ftp_coarse"]["rmse_mixture"] == pytest.approx([1.0] * 5)
    # NLL of the truth: -log(0.25 N(4 m off) + 0.75 N(0)) = log 2 pi - log(0.25 e^-8 + 0.75)
    nll = math.log(2 * math.pi) - math.log(0.25 * math.exp(-8.0) + 0.75)
    assert m["c2ftp_coarse"]["nll"] == pytest.approx([nll] * 5, rel=1e-9)
    # constant velocity (10 m/s) falls t^2 behind: RMSE = minFDE = h^2, minADE 0.04 (e+1)(2e+1)/6
    assert m["cv"]["rmse"] == pytest.approx([1.0, 4.0, 9.0, 16.0, 25.0], rel=1e-5)
    assert m["cv"]["minFDE"] == pytest.approx([1.0, 4.0, 9.0, 16.0, 25.0], rel=1e-5)
    assert m["cv"]["minADE"] == pytest.approx([0.04 * (e + 1) * (2 * e + 1) / 6 for e in (5, 10, 15, 20, 25)], rel=1e-5)
    # the grid's best sample (+1 m/s^2, 0.5 m aside once the ramp is done): 0.5 t^2 behind
    ramp1 = 0.25 ** 2 * (3 - 2 * 0.25)  # smoothstep at 1 s of 4
    assert m["cv_grid"]["minFDE"][0] == pytest.approx(math.hypot(0.5, 0.5 * ramp1), rel=1e-5)
    assert m["cv_grid"]["minFDE"][-1] == pytest.approx(math.hypot(12.5, 0.5), rel=1e-5)
    # miss rates (> 2 m at 5 s): refined 0 of 2, coarse 1 of 2 (2.5 m), grid 2 of 2
    mr = rep["miss_rate_2m"]
    assert (mr["c2ftp"], mr["c2ftp_coarse"], mr["cv_grid"]) == (0.0, 0.5, 1.0)
    # maneuvers: marginal lat keep (1.0), lon braking (0.75) for both; labels lat (0, 2), lon (1, 1)
    assert rep["maneuver_accuracy"]["lat"] == 0.5 and rep["maneuver_accuracy"]["lon"] == 1.0
    assert rep["maneuver_accuracy"]["mode"] == 0.5  # mode 1 = (keep, braking): target 0's label
    assert rep["n_samples"] == 2 and rep["steps"] == 10 and rep["k"] == 2


def test_build_report_jerk_of_each_model_and_of_the_truth():
    """x = a s^3 (steps s) has third difference 6a. Truth a = 0.001; refined samples add
    0.002 / 0.004 (jerk 0.018, 0.030: mean 0.024), coarse samples 0 / 0.01 (0.006, 0.066:
    mean 0.036)."""
    hist, fut = scene()
    fut, hist = fut[:1].copy(), hist[:1]
    s3 = np.arange(T, dtype=np.float64) ** 3
    fut[0, :, 0] += 0.001 * s3
    refined = np.repeat(fut[:, None], 2, 1)
    refined[0, :, :, 0] += np.array([0.002, 0.004])[:, None] * s3
    coarse = np.repeat(fut[:, None], 2, 1)
    coarse[0, 1, :, 0] += 0.01 * s3
    coarse_mean = fut.copy()
    coarse_mean[0, :, 0] += 0.02 * s3  # jerk 0.126: not the truth's
    rep = build_report(fut, refined, coarse, coarse_mean, hist, 3, 2)
    assert rep["jerk"]["truth"] == pytest.approx(6 * 0.001)
    assert rep["jerk"]["c2ftp"] == pytest.approx((6 * 0.003 + 6 * 0.005) / 2)
    assert rep["jerk"]["c2ftp_coarse"] == pytest.approx((6 * 0.001 + 6 * 0.011) / 2)
    assert 6 * 0.005 != pytest.approx(0.024) and 6 * 0.011 != pytest.approx(0.036)  # max over samples


def seed_report(ade, mr, jerk):
    return {"n_samples": 3, "models": {"c2ftp": {"minADE": ade}, "cv": {"rmse": [1.0, 2.0, 3.0, 4.0, 5.0]}},
            "miss_rate_2m": {"c2ftp": mr}, "jerk": {"c2ftp": jerk}}


def test_aggregate_seeds_mean_population_std_min_max_of_three_seeds():
    """Three seeds, skewed so that the mean is not the median: minADE per seed
    (1, 2, 3, 4, 5), (2, 2, 3, 4, 8), (6, 2, 0, 4, 2)."""
    a, b, c = ([1.0, 2, 3, 4, 5], 0.1, 0.01), ([2.0, 2, 3, 4, 8], 0.2, 0.02), ([6.0, 2, 0, 4, 2], 0.6, 0.06)
    out = aggregate_seeds([seed_report(*a), seed_report(*b), seed_report(*c)], [0, 1, 2])
    got = out["models"]["c2ftp"]["minADE"]
    assert got == pytest.approx([(1 + 2 + 6) / 3, 2, (3 + 3 + 0) / 3, 4, (5 + 8 + 2) / 3])
    assert got[0] != pytest.approx(2.0)  # the median of 1, 2, 6
    sp = out["spread"]["c2ftp"]["minADE"]
    # population std (ddof 0): at 1 s the deviations -2, -1, 3 -> sqrt(14 / 3) (ddof 1: sqrt(7))
    assert sp["std"][0] == pytest.approx(math.sqrt(14 / 3)) and sp["std"][1] == 0.0
    assert sp["std"][4] == pytest.approx(math.sqrt((0 + 9 + 9) / 3))
    assert sp["min"] == [1.0, 2, 0, 4, 2] and sp["max"] == [6.0, 2, 3, 4, 8]
    assert sp["per_seed"] == [a[0], b[0], c[0]]
    assert out["spread"]["cv"]["rmse"]["std"] == [0.0] * 5 and out["models"]["cv"]["rmse"] == [1.0, 2, 3, 4, 5]
    assert out["miss_rate_2m"]["c2ftp"] == pytest.approx((0.1 + 0.2 + 0.6) / 3)  # not the median 0.2
    assert out["miss_rate_2m_per_seed"]["c2ftp"] == [0.1, 0.2, 0.6]
    assert out["jerk"]["c2ftp"] == pytest.approx((0.01 + 0.02 + 0.06) / 3)
    assert out["seeds"] == [0, 1, 2] and out["n_samples"] == 3


def test_add_wta_mean_and_population_std_over_three_checkpoints():
    """Three checkpoints whose samples lie 1, 2.5 and 6 m aside (x) at every step: minADE =
    minFDE = the offset; misses (> 2 m) 0, 1, 1."""
    _, fut = scene()
    runs = {f"seed{i}": along(fut, np.full((2, 2, T), d), (1.0, 0.0)) for i, d in enumerate((1.0, 2.5, 6.0))}
    rep = {"models": {}, "miss_rate_2m": {}}
    add_wta(rep, runs, fut)
    mean = (1.0 + 2.5 + 6.0) / 3
    assert rep["models"]["wta_mlp"]["minADE"] == pytest.approx([mean] * 5)
    assert rep["models"]["wta_mlp"]["minFDE"] == pytest.approx([mean] * 5) and mean != pytest.approx(2.5)
    assert rep["miss_rate_2m"]["wta_mlp"] == pytest.approx(2 / 3)
    assert rep["miss_rate_2m"]["wta_mlp_seed0"] == 0.0 and rep["miss_rate_2m"]["wta_mlp_seed1"] == 1.0
    assert rep["models"]["wta_mlp_seed2"]["minFDE"] == pytest.approx([6.0] * 5)
    sd = rep["wta_mlp_training_seeds"]
    std = math.sqrt(((1 - mean) ** 2 + (2.5 - mean) ** 2 + (6 - mean) ** 2) / 3)
    assert sd["minADE_std"] == pytest.approx([std] * 5) and sd["minFDE_std"] == pytest.approx([std] * 5)
    assert sd["miss_rate_2m_std"] == pytest.approx(math.sqrt(((0 - 2 / 3) ** 2 + 2 * (1 - 2 / 3) ** 2) / 3))
    assert sd["checkpoints"] == ["seed0", "seed1", "seed2"]


def test_the_wta_peers_motion_classes_use_the_reports_sample_interval():
    """A window standing at dt 0.3 s (still over its last 3 steps, the 0.9 s window) but not at
    0.2 s (its last 5 steps cover 1 m of motion): the peer's by-class figures follow the dt the report was given."""
    from c2ftp.evaluation.report import add_wta
    hist = np.zeros((1, 16, 2))
    hist[0, :-4, 1] = -1.0  # moved 1 m up to 4 steps ago, still since
    fut = np.zeros((1, 25, 2))
    samples = np.zeros((1, 2, 25, 2))
    for dt, cls in ((0.3, "standing"), (0.2, "straight")):
        rep = {"models": {}, "miss_rate_2m": {}, "by_motion_class": {"models": {}}}
        add_wta(rep, samples, fut, hist=hist, dt_s=dt)
        got = rep["by_motion_class"]["models"]["wta_mlp"]
        assert got[cls] is not None and got[cls]["n"] == 1, (dt, got)
