"""The CTRA grid baseline (c2ftp/metrics/kinematic_grid.py: ctra_rollout / ctra_grid /
choose_ctra) on motion known by construction: omega = a = 0 is constant velocity exactly,
omega = v / R stays on the circle of radius R, a braking car stops and does not reverse."""
from __future__ import annotations

import numpy as np
import pytest

from c2ftp.metrics.kinematic_grid import (CTRA_CANDIDATES, CtraSpec, GridSpec, choose_ctra, ctra_grid,
                                          ctra_rollout, kinematic_grid)
from c2ftp.metrics.trajectory import constant_velocity

DT = 0.2
T_H = np.arange(-15, 1) * DT
T_F = np.arange(1, 26) * DT


def line(vx, vy):
    return np.stack([vx * T_H, vy * T_H], -1)[None]


def circle(r, v, left=True):
    """History and future on a circle of radius r at v m/s, heading +y now."""
    s = 1.0 if left else -1.0

    def at(t):
        phi = v / r * t
        return np.stack([s * (-r + r * np.cos(phi)), r * np.sin(phi)], -1)
    return at(T_H)[None], at(T_F)[None]


def test_rollout_with_no_turn_and_no_acceleration_is_constant_velocity_exactly():
    rng = np.random.default_rng(0)
    hist = np.cumsum(rng.normal([0.1, 2.0], 0.05, (6, 16, 2)), axis=1)
    hist -= hist[:, -1:]
    v = (hist[:, -1] - hist[:, -2]) / DT  # the last step's velocity: trajectory.constant_velocity
    out = ctra_rollout(np.hypot(v[:, 0], v[:, 1]), np.arctan2(v[:, 1], v[:, 0]), np.zeros((6, 1)),
                       np.zeros((6, 1)), 25, DT)
    assert out[:, 0] == pytest.approx(constant_velocity(hist, 25), abs=1e-5)


def test_grid_sample_with_no_turn_and_no_acceleration_is_the_last_seconds_velocity_kept():
    hist = line(0.3, 10.0)
    s = ctra_grid(hist, 25, DT, CtraSpec(accels=(0.0,), omegas=(0.0,)))
    cv = kinematic_grid(hist, 25, DT, GridSpec(num_accels=1, accel_min=0.0, accel_max=0.0, lat_offset_m=0.0,
                                               lat_keep_s=100.0))
    assert s.shape == (1, 1, 25, 2) and s[0, 0] == pytest.approx(cv[0, 0], abs=1e-5)
    assert s[0, 0, -1] == pytest.approx([1.5, 50.0], abs=1e-4)


@pytest.mark.parametrize("r,v,left", [(15.0, 5.0, True), (40.0, 12.0, False), (8.0, 3.0, True)])
def test_omega_v_over_r_stays_on_the_circle(r, v, left):
    hist, fut = circle(r, v, left)
    w = (1 if left else -1) * v / r
    for spec in (CtraSpec(accels=(0.0,), omegas=(w,)),  # absolute omega = v / R
                 CtraSpec(accels=(0.0,), omegas=(0.0,), relative_omega=True, relative_accel=True),  # estimated
                 CtraSpec(accels=(0.0,), omegas=(w,), heading="frame")):  # the frame's +y is the heading now
        s = ctra_grid(hist, 25, DT, spec)[0, 0]
        centre = np.array([-r if left else r, 0.0])
        assert np.hypot(*(s - centre).T) == pytest.approx(np.full(25, r), abs=1e-4)
        assert s == pytest.approx(fut[0], abs=1e-4)  # and at the true speed: the truth itself


def test_braking_stops_and_never_reverses():
    out = ctra_rollout(np.array([10.0]), np.array([np.pi / 2]), np.array([[-4.0]]), np.array([[0.3]]), 25, DT)[0, 0]
    step = np.linalg.norm(np.diff(out, axis=0), axis=-1)
    assert np.all(step[12:] == 0.0)  # stopped after 2.5 s
    d = np.cumsum(np.r_[np.linalg.norm(out[0]), step])[-1]
    assert d == pytest.approx(10.0 ** 2 / (2 * 4.0), rel=1e-3)  # the braking distance v^2 / 2a


def test_grid_shape_order_and_to_dict():
    g = CtraSpec()
    assert g.k == 20 and g.to_dict() == {"accels": [-2.0, -1.0, 0.0, 1.0], "omegas": [0.0, -0.2, 0.2, -0.4, 0.4],
                                         "relative_accel": False, "relative_omega": False, "heading": "motion",
                                         "k": 20}
    s = ctra_grid(line(0.0, 10.0), 25, DT, g)
    assert s.shape == (1, 20, 25, 2) and s.dtype == np.float32
    # accel-major: sample 5 * i + j has accels[i], omegas[j]; omega 0 goes straight. The
    # last second's 10 m/s is the speed at -0.5 s: now 10 + a / 2, then braking stops at 0
    for i, a in enumerate(g.accels):
        v0 = 10.0 + a / 2
        te = min(5.0, v0 / -a) if a < 0 else 5.0
        assert s[0, 5 * i, -1] == pytest.approx([0.0, v0 * te + a * te ** 2 / 2], abs=1e-3)
    assert s[0, 1, -1, 0] > 1.0 and s[0, 2, -1, 0] < -1.0  # -0.2 turns right (+x), +0.2 left
    assert all(c.k == 20 for c in CTRA_CANDIDATES) and CTRA_CANDIDATES[0].to_dict()["omegas"] == g.to_dict()["omegas"]
    with pytest.raises(ValueError, match="heading"):
        ctra_grid(line(0.0, 10.0), 25, DT, CtraSpec(heading="lane"))


def test_choose_ctra_picks_the_truth_generating_candidate():
    """Futures rolled out by one candidate's first sample: that candidate scores zero."""
    hists = np.concatenate([line(0.0, 8.0), circle(20.0, 6.0)[0], line(0.5, 12.0)])
    truth = CTRA_CANDIDATES[7]
    fut = ctra_grid(hists, 25, DT, truth)[:, 0]
    best, table = choose_ctra(hists, fut, DT)
    assert len(table) == len(CTRA_CANDIDATES)
    row = table[CTRA_CANDIDATES.index(best)]
    assert row["val_minADE_5s"] == pytest.approx(0.0, abs=1e-5) and row["val_minFDE_5s"] == pytest.approx(0.0, abs=1e-5)
