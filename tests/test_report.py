"""The evaluation report (c2ftp/evaluation/report.py) on trajectories whose metrics are known
by construction: a straight 10 m/s track, samples a known distance off it, two sampling seeds
with known values to average, and acceptance flags on hand-set numbers."""
from __future__ import annotations

import numpy as np
import pytest

from c2ftp.evaluation.report import aggregate_seeds, build_report, markdown, summary_ok
from c2ftp.metrics.kinematic_grid import GridSpec

N, K, T = 3, 4, 25


def straight():
    """hist [N, 16, 2] at 10 m/s along y ending at the origin, fut [N, 25, 2] continuing it."""
    t_h = np.arange(-15, 1) * 0.2
    t_f = np.arange(1, T + 1) * 0.2
    hist = np.zeros((N, 16, 2))
    hist[..., 1] = 10.0 * t_h
    fut = np.zeros((N, T, 2))
    fut[..., 1] = 10.0 * t_f
    return hist, fut


def off(fut, dx):
    """K samples per target, sample k shifted along x by dx[k] metres: [N, K, T, 2]."""
    s = np.repeat(fut[:, None], K, 1).copy()
    s[..., 0] += np.asarray(dx, float)[None, :, None]
    return s


def test_build_report_known_metrics_miss_rates_and_jerk():
    hist, fut = straight()
    refined = off(fut, [0.5, 1.0, -2.0, 3.0])  # best sample 0.5 m off at every step
    coarse = off(fut, [2.5, 3.0, -4.0, 5.0])  # best 2.5 m off: a miss (> 2 m at 5 s)
    rep = build_report(fut, refined, coarse, fut + np.array([0.0, 1.0]), hist, steps=10, k=K)
    m = rep["models"]
    assert m["c2ftp"]["minADE"] == pytest.approx([0.5] * 5) and m["c2ftp"]["minFDE"] == pytest.approx([0.5] * 5)
    assert m["c2ftp_coarse"]["minFDE"] == pytest.approx([2.5] * 5)
    assert m["c2ftp_coarse"]["rmse"] == pytest.approx([1.0] * 5)  # the point forecast 1 m ahead
    assert m["cv"]["rmse"] == pytest.approx([0.0] * 5, abs=1e-9)  # the track is constant velocity
    assert rep["miss_rate_2m"]["c2ftp"] == 0.0 and rep["miss_rate_2m"]["c2ftp_coarse"] == 1.0
    assert rep["jerk"]["truth"] == pytest.approx(0.0, abs=1e-9) and rep["jerk"]["c2ftp"] == pytest.approx(0.0, abs=1e-9)
    assert rep["n_samples"] == N and rep["steps"] == 10 and rep["k"] == K
    assert rep["cv_grid"]["chosen_on"] == "default values" and rep["cv_grid"]["spec"] == GridSpec().to_dict()
    assert "vlstm" not in m and "notes" not in rep and "maneuver_accuracy" not in rep


def test_build_report_grid_chosen_on_validation_and_vlstm_note():
    hist, fut = straight()
    s = off(fut, [0.5, 1.0, -2.0, 3.0])
    table = [{"spec": GridSpec().to_dict(), "minFDE": 1.0}]
    rep = build_report(fut, s, s, fut, hist, 3, K, vlstm=fut + np.array([0.3, 0.4]), vlstm_note="trained 2 epochs",
                       grid=(GridSpec(), table))
    assert rep["cv_grid"]["chosen_on"] == "validation split" and rep["cv_grid"]["candidates"] == table
    assert rep["models"]["vlstm"]["rmse"] == pytest.approx([0.5] * 5)
    assert rep["notes"] == {"vlstm": "trained 2 epochs"}


def report(ade, fde, mr, jerk):
    return {"models": {"c2ftp": {"minADE": ade, "minFDE": fde}, "cv": {"rmse": [1.0] * 5}},
            "miss_rate_2m": {"c2ftp": mr}, "jerk": {"c2ftp": jerk}, "n_samples": 7}


def test_aggregate_seeds_mean_spread_and_per_seed():
    a = report([1.0, 2, 3, 4, 5], [2.0] * 5, 0.1, 0.01)
    b = report([5.0, 2, 1, 4, 7], [4.0] * 5, 0.3, 0.03)
    out = aggregate_seeds([a, b], [0, 1])
    assert out["seeds"] == [0, 1] and out["n_samples"] == 7
    assert out["models"]["c2ftp"]["minADE"] == pytest.approx([3.0, 2, 2, 4, 6])
    sp = out["spread"]["c2ftp"]["minADE"]
    assert sp["std"] == pytest.approx([2.0, 0, 1, 0, 1]) and sp["min"] == [1.0, 2, 1, 4, 5]
    assert sp["max"] == [5.0, 2, 3, 4, 7] and sp["per_seed"] == [a["models"]["c2ftp"]["minADE"], b["models"]["c2ftp"]["minADE"]]
    assert out["spread"]["cv"]["rmse"]["std"] == [0.0] * 5  # deterministic: no spread
    assert out["miss_rate_2m"]["c2ftp"] == pytest.approx(0.2) and out["miss_rate_2m_per_seed"]["c2ftp"] == [0.1, 0.3]
    assert out["jerk"]["c2ftp"] == pytest.approx(0.02)


def flags(refined_ade, refined_fde, coarse_ade, coarse_fde, cv_ade, cv_fde, rmse, cv_rmse, mixture=None):
    m = {"c2ftp": {"minADE": refined_ade, "minFDE": refined_fde},
         "c2ftp_coarse": {"minADE": coarse_ade, "minFDE": coarse_fde, "rmse": rmse},
         "cv": {"minADE": cv_ade, "minFDE": cv_fde, "rmse": cv_rmse}}
    if mixture is not None:
        m["c2ftp_coarse"]["rmse_mixture"] = mixture
    return summary_ok({"models": m})


def test_summary_flags_each_on_its_own_numbers():
    up = [1.0, 2.0, 3.0, 4.0, 5.0]
    hi = [v + 1 for v in up]
    ok = flags(up, up, hi, hi, hi, hi, up, hi, mixture=hi)
    assert ok == {"c2ftp_below_coarse_every_horizon": True, "coarse_mixture_rmse_at_most_cv_every_horizon": True,
                  "c2ftp_minADE_below_coarse": True, "c2ftp_minFDE_below_coarse": True, "c2ftp_minADE_below_cv": True,
                  "c2ftp_minFDE_below_cv": True, "coarse_rmse_below_cv": True}
    # refined level with the coarse samples at 1 s only: the every-horizon flag alone falls
    early = [2.0] + up[1:]
    f = flags(early, up, hi, hi, hi, hi, up, hi)
    assert not f["c2ftp_below_coarse_every_horizon"] and f["c2ftp_minADE_below_coarse"]
    assert "coarse_mixture_rmse_at_most_cv_every_horizon" not in f
    f = flags(up, early, hi, hi, hi, hi, up, hi)
    assert not f["c2ftp_below_coarse_every_horizon"] and f["c2ftp_minFDE_below_coarse"]
    # equal at 5 s: not below
    f = flags(up, up, up, hi, up, hi, hi, hi, mixture=hi)
    assert not f["c2ftp_minADE_below_coarse"] and f["c2ftp_minFDE_below_coarse"]
    assert not f["c2ftp_minADE_below_cv"] and f["c2ftp_minFDE_below_cv"] and not f["coarse_rmse_below_cv"]
    assert f["coarse_mixture_rmse_at_most_cv_every_horizon"]  # equal counts as at most
    f = flags(up, up, hi, up, hi, up, up, hi, mixture=[0.0, 0, 0, 0, 9])
    assert not f["c2ftp_minFDE_below_coarse"] and not f["c2ftp_minFDE_below_cv"]
    assert not f["coarse_mixture_rmse_at_most_cv_every_horizon"]


def test_markdown_rows_per_model_and_metric():
    rep = {"n_samples": 5, "steps": 10, "k": 20,
           "models": {"c2ftp": {"minADE": [0.1, 0.2, 0.3, 0.4, 0.5], "minFDE": [1, 2, 3, 4, 5.4321]}},
           "miss_rate_2m": {"c2ftp": 0.0625}, "jerk": {"truth": 0.05, "c2ftp": 0.01234},
           "maneuver_accuracy": {"lat": 0.9, "lon": None}}
    lines = markdown(rep).splitlines()
    assert lines[0] == "n = 5, tau = 10, K = 20 (metres)"
    assert "| c2ftp | minADE | 0.100 | 0.200 | 0.300 | 0.400 | 0.500 |" in lines
    assert "| c2ftp | minFDE | 1.000 | 2.000 | 3.000 | 4.000 | 5.432 |" in lines
    assert "miss rate (minFDE at 5 s > 2 m): c2ftp 0.062" in lines
    assert "jerk, mean |third difference| (m/step^3): truth 0.0500, c2ftp 0.0123" in lines
    assert "maneuver accuracy (most probable vs labels): lat 0.900" in lines
    bare = markdown({"n_samples": 1, "steps": 3, "k": 2, "models": {}})
    assert "miss rate" not in bare and "jerk" not in bare and "maneuver" not in bare


def test_add_wta_one_run_has_no_per_seed_entries_and_several_have_a_spread_per_horizon():
    from c2ftp.evaluation.report import add_wta
    hist, fut = straight()
    one = {"models": {}, "miss_rate_2m": {}}
    add_wta(one, off(fut, [1.0, 2.0, 3.0, 4.0]), fut)
    assert set(one["models"]) == {"wta_mlp"} and set(one["miss_rate_2m"]) == {"wta_mlp"}
    assert "wta_mlp_training_seeds" not in one and one["models"]["wta_mlp"]["minADE"] == pytest.approx([1.0] * 5)
    two = {"models": {}, "miss_rate_2m": {}}
    add_wta(two, {"a": off(fut, [1.0] * 4), "b": off(fut, [3.0] * 4)}, fut)
    sd = two["wta_mlp_training_seeds"]
    assert sd["checkpoints"] == ["a", "b"] and sd["minADE_std"] == pytest.approx([1.0] * 5)
    assert sd["minFDE_std"] == pytest.approx([1.0] * 5) and sd["miss_rate_2m_std"] == pytest.approx(0.5)
    assert two["models"]["wta_mlp"]["minFDE"] == pytest.approx([2.0] * 5)
    assert two["miss_rate_2m"] == {"wta_mlp": 0.5, "wta_mlp_a": 0.0, "wta_mlp_b": 1.0}


def test_aggregate_of_one_seed_is_that_report_with_zero_spread():
    a = report([1.0, 2, 3, 4, 5], [2.0] * 5, 0.1, 0.01)
    out = aggregate_seeds([a], [4])
    assert out["seeds"] == [4] and out["models"]["c2ftp"]["minADE"] == [1.0, 2, 3, 4, 5]
    assert out["spread"]["c2ftp"]["minADE"]["std"] == [0.0] * 5 and out["miss_rate_2m_per_seed"]["c2ftp"] == [0.1]
    assert out["jerk"] == {"c2ftp": 0.01} and out["miss_rate_2m"] == {"c2ftp": 0.1}


def test_build_report_maneuver_accuracy_reads_lateral_and_longitudinal_labels():
    """Mode probabilities one-hot on mode lat * 2 + lon = (2, 1): lateral 1, longitudinal 0,
    for every target; labels lat (1, 1, 0), lon (0, 1, 0): lateral 2/3, longitudinal 2/3."""
    hist, fut = straight()
    s = off(fut, [0.5, 1.0, -2.0, 3.0])
    probs = np.zeros((N, 6))
    probs[:, 2] = 1.0
    gauss = np.zeros((N, 6, T, 5))
    gauss[..., :2], gauss[..., 2:4] = fut[:, None], 1.0
    rep = build_report(fut, s, s, fut, hist, 3, K, coarse=(gauss, probs),
                       labels=(np.array([1, 1, 0]), np.array([0, 1, 0])))
    acc = rep["maneuver_accuracy"]
    assert acc["lat"] == pytest.approx(2 / 3) and acc["lon"] == pytest.approx(2 / 3) and acc["mode"] == pytest.approx(1 / 3)
    assert "maneuver_accuracy" not in build_report(fut, s, s, fut, hist, 3, K, coarse=(gauss, probs))


def test_build_report_grid_uses_the_chosen_spec():
    """A grid of a single acceleration (0) and tiny lateral offsets on a constant-velocity
    track: every sample near the truth (minFDE ~ 0); the default grid's best sample is not."""
    hist, fut = straight()
    s = off(fut, [0.5, 1.0, -2.0, 3.0])
    cv_only = GridSpec(accel_min=0.0, accel_max=0.0, num_accels=1, lat_offset_m=0.001)
    rep = build_report(fut, s, s, fut, hist, 3, K, grid=(cv_only, None))
    assert rep["models"]["cv_grid"]["minFDE"][-1] < 0.01
    assert build_report(fut, s, s, fut, hist, 3, K)["models"]["cv_grid"]["minFDE"][-1] > 0.05
