"""c2ftp/metrics/trajectory.py against answers known by construction (the metrics every
reported number rests on)."""
import math

import numpy as np
import pytest

from c2ftp.metrics.trajectory import (calibration_error, jerk, maneuver_accuracy, mixture_nll, rmse_by_horizon)

T = 25


def test_rmse_reads_each_horizons_own_step():
    # the error grows with the step: (3, 4) x (step + 1) / 5 -> 5 (step + 1) / 5 m at step s
    fut = np.zeros((2, T, 2))
    pred = np.zeros((2, T, 2))
    s = np.arange(T)
    pred[:, :, 0] = 3 * (s + 1) / 5
    pred[:, :, 1] = 4 * (s + 1) / 5
    fut[1] = 1.0
    pred[1] += 1.0  # the same error on a shifted truth
    assert rmse_by_horizon(pred, fut) == pytest.approx([5.0, 10.0, 15.0, 20.0, 25.0])
    pred[1, 4, 0] += 2.0  # sample 1 off by (5, 4) at 1 s (step 4), sample 0 by (3, 4)
    assert rmse_by_horizon(pred, fut)[0] == pytest.approx(math.sqrt((25 + 41) / 2))


def test_jerk_of_cubics_and_of_quadratics():
    """The third difference of a*t^3 per unit step is 6a at every step; of a quadratic 0."""
    t = np.arange(T, dtype=np.float64)
    traj = np.zeros((2, 3, T, 2))
    for n in range(2):
        for k in range(3):
            a, b = 0.01 * (n + 1), 0.02 * k
            traj[n, k, :, 0] = a * t ** 3
            traj[n, k, :, 1] = b * t ** 3 + 5 * t ** 2 - t
    got = jerk(traj)
    assert got.shape == (2, 3)
    want = np.array([[6 * math.hypot(0.01 * (n + 1), 0.02 * k) for k in range(3)] for n in range(2)])
    np.testing.assert_allclose(got, want, rtol=1e-9)
    assert jerk(np.stack([t ** 2, -3 * t], -1)) == pytest.approx(0.0, abs=1e-9)
    # a kink: the velocity steps from 0 to 1 at t = 10, so the second difference is 1 at one
    # step and the third difference +1 then -1: |d3| = 1 at 2 of the 22 steps
    kink = np.stack([np.maximum(t - 10, 0.0), np.zeros(T)], -1)
    assert jerk(kink) == pytest.approx(2 / 22)


def _gauss(mx, my, sx, sy, rho):
    g = np.zeros((1, 1, T, 5))
    g[..., 0], g[..., 1], g[..., 2], g[..., 3], g[..., 4] = mx, my, sx, sy, rho
    return g


def _density(x, mu, sx, sy, rho):
    cov = np.array([[sx * sx, rho * sx * sy], [rho * sx * sy, sy * sy]])
    d = np.asarray(x) - np.asarray(mu)
    return math.exp(-0.5 * d @ np.linalg.solve(cov, d)) / (2 * math.pi * math.sqrt(np.linalg.det(cov)))


def test_mixture_nll_by_hand_at_every_horizon():
    """Two modes, the truth moving; -log (0.3 N1 + 0.7 N2) by the covariance-matrix density."""
    g = np.concatenate([_gauss(1.0, 2.0, 2.0, 0.5, 0.3), _gauss(-1.0, 5.0, 1.0, 3.0, -0.6)], axis=1)
    s = np.arange(T)
    g[0, 0, :, 1] += 0.1 * s  # mode 1's mean moves ahead
    fut = np.stack([0.2 * s, 0.3 * s], -1)[None]
    probs = np.array([[0.3, 0.7]])
    got = mixture_nll(g, probs, fut)
    want = []
    for h in range(1, 6):
        e = 5 * h - 1
        p1 = _density(fut[0, e], (1.0, 2.0 + 0.1 * e), 2.0, 0.5, 0.3)
        p2 = _density(fut[0, e], (-1.0, 5.0), 1.0, 3.0, -0.6)
        want.append(-math.log(0.3 * p1 + 0.7 * p2))
    np.testing.assert_allclose(got, want, rtol=1e-9)


def test_maneuver_accuracy_marginals_joint_and_recalls():
    # modes m = lat * 2 + lon; rows chosen so the joint argmax and the marginals disagree
    probs = np.array([
        [0.00, 0.00, 0.35, 0.00, 0.30, 0.35],  # joint argmax mode 2 (left, normal), lat marginal right
        [0.10, 0.50, 0.00, 0.00, 0.40, 0.00],  # joint argmax mode 1 (keep, braking), lon marginal a tie
        [0.00, 0.00, 0.00, 0.00, 0.20, 0.80],  # right, braking
    ])
    lat = np.array([2, 0, 2])
    lon = np.array([0, 1, 1])
    got = maneuver_accuracy(probs, lat, lon)
    # lat marginals: [0, 0.35, 0.65] -> right (ok); [0.6, 0, 0.4] -> keep (ok); right (ok)
    assert got["lat"] == pytest.approx(1.0)
    # lon marginals: [0.65, 0.35] -> normal (label 0: ok); [0.5, 0.5] -> normal (label 1: wrong); [0.2, 0.8] -> braking (ok)
    assert got["lon"] == pytest.approx(2 / 3)
    # joint argmax: 2 (label 4: wrong), 1 (label 1: ok), 5 (label 5: ok)
    assert got["mode"] == pytest.approx(2 / 3)
    assert got["lat_recall_right"] == pytest.approx(1.0) and got["lat_recall_keep"] == pytest.approx(1.0)
    assert got["lat_recall_left"] is None  # no left lane change among the labels
    assert got["mode_ece"] == pytest.approx(calibration_error(probs, lat * 2 + lon))
    assert got["mode_ece"] != pytest.approx(calibration_error(probs, lat * 2 - lon))


def test_calibration_error_bin_edges():
    # 0.62 (right) and 0.68 (wrong) share the 0.6 bin of 10: |0.5 - 0.65| x 2/4;
    # 0.85 (wrong) and 0.95 (right) are in bins 8 and 9: |0 - 0.85| / 4 + |1 - 0.95| / 4
    probs = np.array([[0.62, 0.38], [0.68, 0.32], [0.85, 0.15], [0.95, 0.05]])
    label = np.array([0, 1, 1, 0])
    want = 0.5 * 0.15 + 0.25 * 0.85 + 0.25 * 0.05
    assert calibration_error(probs, label) == pytest.approx(want)
    # certain and wrong: confidence 1.0 falls in the last bin, not outside every bin
    assert calibration_error(np.array([[1.0, 0.0]]), np.array([1])) == pytest.approx(1.0)
