"""What each reported metric MEANS (c2ftp/metrics/trajectory.py, kinematic_grid.py), pinned on
inputs known by construction: every expected value is hand arithmetic, and each test also
shows that the most plausible wrong definitions give another number on the same input (so
a one-line slip in the definition fails here)."""
from __future__ import annotations

import math

import numpy as np
import pytest

from c2ftp.metrics.kinematic_grid import GridSpec, kinematic_grid, miss_rate
from c2ftp.metrics.trajectory import (calibration_error, constant_velocity, deterministic_report, jerk,
                                     maneuver_accuracy, min_ade_fde, mixture_nll, rmse_by_horizon)

T = 25
UNIT = np.array([0.6, 0.8])  # a unit direction: an offset of d metres along it is d metres away


def truth(n=2):
    """[n, 25, 2]: straight at 10 m/s along y (2 m per 0.2 s step), target i 3.5 i m aside."""
    f = np.zeros((n, T, 2))
    f[..., 1] = 2.0 * np.arange(1, T + 1)
    f[..., 0] = 3.5 * np.arange(n)[:, None]
    return f


def at_distance(fut, dist, direction=UNIT):
    """samples [N, K, T, 2] lying dist [N, K, T] metres from fut along ``direction``."""
    return fut[:, None] + np.asarray(dist, np.float64)[..., None] * np.asarray(direction, np.float64)


def profile():
    """Distances [2, 2, 25] of two targets' two samples from the truth, step by step:
    target 0: sample 0 is 1 m off everywhere, sample 1 exact for steps 0-4 then 2 m off;
    target 1: sample 0 is 3 m off everywhere, sample 1 3.5 m off except exact at step 4
    (the end of 1 s) and at steps 20-22 and 24 (not 23) of the last second."""
    d = np.zeros((2, 2, T))
    d[0, 0] = 1.0
    d[0, 1, 5:] = 2.0
    d[1, 0] = 3.0
    d[1, 1] = 3.5
    d[1, 1, 4] = 0.0
    d[1, 1, 20:23] = 0.0
    d[1, 1, 24] = 0.0
    return d


# minADE(h) = mean_N min_k mean_{steps < 5h}; minFDE(h) = mean_N min_k at step 5h - 1
WANT_ADE = [(0.0 + 14 / 5) / 2,          # 1 s: target 0 sample 1 exact; target 1 sample 1 (3.5 x 4 + 0) / 5 = 2.8
            (1.0 + 3.0) / 2,             # 2 s: target 0 both 1.0 (sample 1: 2 x 5 / 10); target 1 sample 0 (3.5 x 9 / 10 > 3)
            (1.0 + 3.0) / 2,             # 3 s: sample 1 of target 0 2 x 10 / 15 = 1.33 > 1
            (1.0 + 3.0) / 2,             # 4 s: 2 x 15 / 20 = 1.5 > 1; target 1 3.5 x 19 / 20 = 3.325 > 3
            (1.0 + 3.5 * 20 / 25) / 2]   # 5 s: target 1 sample 1 3.5 x 20 / 25 = 2.8 < 3
WANT_FDE = [(0.0 + 0.0) / 2,             # step 4: target 0 sample 1 exact, target 1 sample 1 exact
            (1.0 + 3.0) / 2,             # step 9
            (1.0 + 3.0) / 2,             # step 14
            (1.0 + 3.0) / 2,             # step 19
            (1.0 + 0.0) / 2]             # step 24: target 0 min(1, 2), target 1 min(3, 0)


def test_min_ade_fde_by_horizon_by_hand():
    d = profile()
    ade, fde = min_ade_fde(at_distance(truth(), d), truth())
    assert WANT_ADE == pytest.approx([1.4, 2.0, 2.0, 2.0, 1.9])
    assert ade == pytest.approx(WANT_ADE, abs=1e-9)
    assert fde == pytest.approx(WANT_FDE, abs=1e-9)
    # the plausible wrong definitions give other numbers on this input
    ends = [5, 10, 15, 20, 25]
    per_step_min = [d[:, :, :e].min(1).mean() for e in ends]                  # min over K per step
    batch_min = [d[:, :, :e].mean(-1).mean(0).min() for e in ends]            # min over K of the batch mean
    one_short = [d[:, :, :e - 1].mean(-1).min(-1).mean() for e in ends]       # steps < 5h - 1
    one_long = [d[:, :, :e + 1].mean(-1).min(-1).mean() for e in ends[:-1]]   # steps <= 5h
    mean_k = [d[:, :, :e].mean(-1).mean(-1).mean() for e in ends]             # mean over K
    for wrong in (per_step_min, batch_min, mean_k):
        assert wrong != pytest.approx(WANT_ADE, abs=1e-6)
    assert one_short[0] != pytest.approx(WANT_ADE[0]) and one_long[0] != pytest.approx(WANT_ADE[0])
    fde_next = [d[:, :, e].min(-1).mean() for e in ends[:-1]]                 # step 5h (one late)
    fde_prev = [d[:, :, e - 2].min(-1).mean() for e in ends]                  # step 5h - 2
    fde_last = [d[:, :, -1].min(-1).mean()] * 5                               # always the last step
    fde_batch = [d[:, :, e - 1].mean(0).min() for e in ends]                  # min over K of the batch mean
    assert fde_next[0] != pytest.approx(WANT_FDE[0]) and fde_prev[-1] != pytest.approx(WANT_FDE[-1])
    assert fde_last != pytest.approx(WANT_FDE) and fde_batch[-1] != pytest.approx(WANT_FDE[-1])
    assert max(WANT_FDE) != pytest.approx(np.mean(WANT_FDE))


def test_min_ade_fde_of_one_horizon_asked():
    d = profile()
    ade, fde = min_ade_fde(at_distance(truth(), d), truth(), horizons=(5,))
    assert ade == pytest.approx([WANT_ADE[-1]]) and fde == pytest.approx([WANT_FDE[-1]])


def test_rmse_by_horizon_is_the_root_of_the_mean_square_at_each_horizons_step():
    """Target 0 is (3, 4) m off at step 4 only (1 s); target 1 1 m off everywhere:
    RMSE@1s = sqrt((25 + 1) / 2), RMSE@2..5s = sqrt((0 + 1) / 2)."""
    fut = truth()
    pred = fut.copy()
    pred[0, 4] += (3.0, 4.0)
    pred[1] += UNIT
    got = rmse_by_horizon(pred, fut)
    want = [math.sqrt((25 + 1) / 2)] + [math.sqrt((0 + 1) / 2)] * 4
    assert got == pytest.approx(want, abs=1e-9)
    assert (5 + 1) / 2 != pytest.approx(want[0])                       # mean displacement (no square)
    assert math.sqrt((25 + 5 * 1) / (2 * 5)) != pytest.approx(want[0])  # mean over the steps up to 1 s
    assert math.sqrt((0 + 1) / 2) != pytest.approx(want[0])            # step 5 (one late)


def test_deterministic_report_of_constant_velocity_on_an_accelerating_truth():
    """History at 10 m/s ending at the origin; the truth accelerates at 2 m/s^2:
    y = 10 t + t^2, so constant velocity (10 m/s) is t^2 short at t = 0.2 (s + 1):
    RMSE = minFDE = h^2 at h s; minADE@h = mean_{j<=5h} (0.2 j)^2 = 0.04 (e + 1)(2e + 1) / 6."""
    hist = np.zeros((1, 16, 2))
    hist[0, :, 1] = 2.0 * np.arange(-15, 1)
    t = 0.2 * np.arange(1, T + 1)
    fut = np.stack([np.zeros(T), 10 * t + t ** 2], -1)[None]
    rep = deterministic_report(constant_velocity(hist, T), fut)
    assert rep["rmse"] == pytest.approx([1.0, 4.0, 9.0, 16.0, 25.0], rel=1e-5)
    assert rep["minFDE"] == pytest.approx([1.0, 4.0, 9.0, 16.0, 25.0], rel=1e-5)
    want_ade = [0.04 * (e + 1) * (2 * e + 1) / 6 for e in (5, 10, 15, 20, 25)]
    assert want_ade[0] == pytest.approx(0.44) and want_ade[-1] == pytest.approx(8.84)
    assert rep["minADE"] == pytest.approx(want_ade, rel=1e-5)


def test_constant_velocity_repeats_the_last_displacement_from_the_last_position():
    """The history moves 2 m per step, then 1 m in its last step (x fixed at 2): the future
    is 1 m per step from the last position, (2, k) at step k = 1..25; the last second's mean
    displacement would be (0 - (-9)) / 5 = 1.8 m per step."""
    y = np.r_[-1.0 - 2.0 * np.arange(14, 0, -1), -1.0, 0.0]
    hist = np.stack([np.full(16, 2.0), y], -1)[None]
    assert hist[0, -1, 1] - hist[0, -2, 1] == 1.0 and (hist[0, -1, 1] - hist[0, -6, 1]) / 5 == 1.8
    cv = constant_velocity(hist, T)
    assert cv.shape == (1, T, 2)
    np.testing.assert_allclose(cv[0, :, 1], np.arange(1, T + 1) * 1.0)
    np.testing.assert_allclose(cv[0, :, 0], 2.0)
    assert cv[0, 0, 1] != 0.0  # the first future step is one step ahead, not the present


def test_jerk_is_the_mean_norm_of_the_third_difference():
    """x = y = a s^3 at steps s: the third difference is (6a, 6a), norm 6 sqrt(2) a, at each of
    the 22 steps; a second difference (6a s + 6a) or an L1 norm (12a) would differ."""
    a = 0.01
    s = np.arange(T, dtype=np.float64)
    traj = np.stack([a * s ** 3, a * s ** 3], -1)
    assert jerk(traj) == pytest.approx(6 * math.sqrt(2) * a, rel=1e-9)
    # a jump of 1 m at step 10 (x only): third differences +1, -2, +1 at 3 of the 22 steps
    step = np.stack([(s >= 10).astype(float), np.zeros(T)], -1)
    assert jerk(step) == pytest.approx((1 + 2 + 1) / 22)
    assert (1 + 2 + 1) / 22 != pytest.approx(2.0)            # the max
    assert (1 + 1) / 23 != pytest.approx((1 + 2 + 1) / 22)   # second difference (+1, -1 of 23)
    assert 1 / 24 != pytest.approx((1 + 2 + 1) / 22)         # first difference (one 1 of 24)


def test_mixture_nll_is_the_mean_over_targets_of_the_log_sum_over_modes():
    """Unit, uncorrelated Gaussians. Target 0: modes (0.5, 0.5), one on the truth, one 2 m
    off: -log(0.5 (1 + e^-2) / 2 pi). Target 1: one mode (p = 1), off the truth by
    (0.6, 0.8)(s + 1) / 5 at step s: 1 m at 1 s, 5 m at 5 s: log 2 pi + d^2 / 2."""
    fut = truth()
    g = np.zeros((2, 2, T, 5))
    g[..., :2] = fut[:, None]
    g[..., 2:4] = 1.0
    g[0, 1, :, 0] += 2.0
    g[1, 0, :, :2] += (np.arange(1, T + 1) / 5)[:, None] * UNIT
    g[1, 1, :, :2] += 100.0  # probability 0: its density must not count
    probs = np.array([[0.5, 0.5], [1.0, 0.0]])
    got = mixture_nll(g, probs, fut)
    l2pi = math.log(2 * math.pi)
    t0 = l2pi - math.log(0.5 * (1 + math.exp(-2.0)))
    want = [(t0 + l2pi + h * h / 2) / 2 for h in (1, 2, 3, 4, 5)]  # target 1 is h m off at h s
    np.testing.assert_allclose(got, want, rtol=1e-9)
    assert (t0 + l2pi + 12.5) != pytest.approx(want[-1])  # the sum over targets
    assert ((l2pi + math.log(2)) + l2pi + 12.5) / 2 != pytest.approx(want[-1])  # the best mode only
    assert (t0 + l2pi + 4.8 ** 2 / 2) / 2 != pytest.approx(want[-1])  # step 23 (one early)


def maneuver_rows():
    """8 targets, modes m = lat * 2 + lon (lat 0 keep, 1 left, 2 right; lon 0 normal, 1 braking):
    (labels (lat, lon), {mode: probability})."""
    return [((0, 0), {0: 1.0}),                 # keep, normal, mode 0: all right
            ((0, 1), {2: 0.9, 1: 0.1}),         # left / normal / mode 2: all wrong
            ((0, 0), {0: 0.7, 5: 0.3}),         # keep, normal, mode 0: right
            ((1, 1), {3: 0.8, 0: 0.2}),         # left, braking, mode 3: right
            ((2, 1), {4: 0.4, 1: 0.3, 3: 0.3}),  # lat right (0.4 > 0.3, 0.3), lon braking (0.6) right; mode 4 wrong
            ((2, 0), {2: 0.6, 4: 0.4}),         # lat left: wrong; lon normal: right; mode 2 wrong
            ((2, 0), {4: 0.9, 0: 0.1}),         # right, normal, mode 4: right
            ((2, 1), {0: 0.4, 4: 0.3, 5: 0.3})]  # lat right (0.6 vs keep 0.4): right; lon normal (0.7): wrong; mode 0 wrong


def test_maneuver_accuracy_marginals_joint_recalls_and_calibration():
    rows = maneuver_rows()
    probs = np.zeros((len(rows), 6))
    for i, (_, p) in enumerate(rows):
        for m, v in p.items():
            probs[i, m] = v
    lat = np.array([r[0][0] for r in rows])
    lon = np.array([r[0][1] for r in rows])
    got = maneuver_accuracy(probs, lat, lon)
    assert got["lat"] == pytest.approx(6 / 8)   # rows 0, 2, 3, 4, 6, 7
    assert got["lon"] == pytest.approx(6 / 8)   # all but rows 1 and 7
    assert got["mode"] == pytest.approx(4 / 8)  # rows 0, 2, 3, 6
    # recall: of the targets with that label, the share predicted so
    assert got["lat_recall_keep"] == pytest.approx(2 / 3)   # labels keep: rows 0, 1, 2; right at 0, 2
    assert got["lat_recall_left"] == pytest.approx(1 / 1)   # label left: row 3
    assert got["lat_recall_right"] == pytest.approx(3 / 4)  # labels right: rows 4-7; right at 4, 6, 7
    # precision (of the targets predicted so, the share so labelled) would be 1, 1/3, 1
    assert (2 / 3, 1.0, 3 / 4) != pytest.approx((1.0, 1 / 3, 1.0))
    # the lateral class read off the most probable joint mode (not the marginal): row 7 keep,
    # right recall 2/4, lat accuracy 5/8; lon off the joint mode: rows 1, 4, 7 wrong, 5/8
    joint_lat = probs.argmax(1) // 2
    assert np.mean(joint_lat == lat) == pytest.approx(5 / 8) and np.mean(probs.argmax(1) % 2 == lon) == pytest.approx(5 / 8)
    # the mode's calibration (top-label ECE, 10 bins): bin 9 rows 0, 1, 6 (1.0 right, 0.9 wrong,
    # 0.9 right): 3/8 |2/3 - 2.8/3|; bin 8 row 3 (0.8 right); bin 7 row 2 (0.7 right); bin 6
    # row 5 (0.6 wrong); bin 4 rows 4, 7 (0.4, 0.4, both wrong)
    want_ece = 3 / 8 * (0.8 / 3) + 1 / 8 * 0.2 + 1 / 8 * 0.3 + 1 / 8 * 0.6 + 2 / 8 * 0.4
    assert want_ece == pytest.approx(0.3375)
    assert got["mode_ece"] == pytest.approx(want_ece)
    assert calibration_error(probs, lat * 2 + lon) == pytest.approx(want_ece)
    assert 0.6 != pytest.approx(want_ece)  # the largest bin gap (MCE)
    assert (0.8 / 3 + 0.2 + 0.3 + 0.6 + 0.4) / 5 != pytest.approx(want_ece)  # unweighted over bins


def test_calibration_error_weights_bins_by_their_share_of_samples():
    """Three samples at confidence 0.55 (two right) and one at 0.95 (wrong):
    3/4 |2/3 - 0.55| + 1/4 |0 - 0.95|; by equal bin weights it would be (0.1167 + 0.95) / 2."""
    probs = np.array([[0.55, 0.45], [0.55, 0.45], [0.45, 0.55], [0.95, 0.05]])
    label = np.array([0, 0, 0, 1])  # rows 0, 1 right; row 2 predicts 1: wrong; row 3 wrong
    want = 3 / 4 * abs(2 / 3 - 0.55) + 1 / 4 * abs(0.0 - 0.95)
    assert calibration_error(probs, label) == pytest.approx(want)
    assert (abs(2 / 3 - 0.55) + 0.95) / 2 != pytest.approx(want)


def test_miss_rate_is_the_share_whose_best_endpoint_is_more_than_2_m_off():
    """Four targets, two samples: the best endpoint (step 24) 1.5, 2.0 (not a miss: > 2 m
    is), 2.5 and 3 m off; earlier steps far off (only the end counts): 2 of 4 miss."""
    fut = truth(4)
    d = np.full((4, 2, T), 50.0)
    d[:, :, -1] = [[1.5, 9.0], [2.0, 2.0], [2.5, 4.0], [3.0, 3.0]]
    d[:, :, -2] = 0.0  # a step early every sample is exact
    s = at_distance(fut, d, (1.0, 0.0))  # along x: the distances are exact in floating point
    assert miss_rate(s, fut) == pytest.approx(2 / 4)
    assert np.mean(d[:, :, -1].min(1) >= 2.0) == pytest.approx(3 / 4)  # >= would count 2.0 m
    assert np.mean(d[:, :, -1].mean(1) > 2.0) == pytest.approx(3 / 4)  # the mean over samples
    assert np.mean(d[:, :, -2].min(1) > 2.0) == 0.0                     # a step early
    assert miss_rate(s, fut, threshold_m=2.5) == pytest.approx(1 / 4)
    assert miss_rate(s, fut, threshold_m=1.0) == pytest.approx(4 / 4)


def test_kinematic_grid_velocity_from_the_last_second_and_each_acceleration():
    """History: 8 m/s for 2 s then 12 m/s for the last second (dt 0.2): the grid's velocity is
    the last second's (12 m/s, not the last 2 s's 10 or 3 s's), along y; accelerations
    (-1, 1): y = 12 t -+ t^2 / 2; lateral 0 velocity, offsets +-0.5 m by smoothstep over 4 s."""
    dt = 0.2
    v = np.r_[np.full(10, 8.0), np.full(5, 12.0)]
    y = np.r_[0.0, np.cumsum(v * dt)]
    y -= y[-1]
    hist = np.stack([np.zeros(16), y], -1)[None]
    g = GridSpec(accel_min=-1.0, accel_max=1.0, num_accels=2, lat_offset_m=0.5, lat_ramp_s=4.0, lat_keep_s=0.5)
    s = kinematic_grid(hist, T, dt, g)
    assert s.shape == (1, 4, T, 2)
    t5 = 5.0
    # order: offset -0.5 (accels -1, +1), offset +0.5 (accels -1, +1)
    assert s[0, :, -1, 1] == pytest.approx([12 * t5 - 12.5, 12 * t5 + 12.5, 12 * t5 - 12.5, 12 * t5 + 12.5], abs=1e-4)
    assert s[0, :, -1, 0] == pytest.approx([-0.5, -0.5, 0.5, 0.5], abs=1e-5)
    assert s[0, 2, 4, 0] == pytest.approx(0.5 * (0.25 ** 2 * (3 - 2 * 0.25)), abs=1e-6)  # t = 1 s: smoothstep(1/4)
    assert 10.0 * t5 - 12.5 != pytest.approx(12 * t5 - 12.5)  # a 2 s window
