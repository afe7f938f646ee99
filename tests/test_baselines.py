"""The kinematic-grid baseline and the miss rate against hand computations (numpy only)."""
from __future__ import annotations

import numpy as np
import pytest

from c2ftp.metrics.kinematic_grid import GridSpec, choose_grid, kinematic_grid, miss_rate


def straight_hist(vx=0.5, vy=12.0, dt=0.2):
    t = dt * (np.arange(16) - 15)
    return np.stack([vx * t, vy * t], axis=-1)[None].astype(np.float32)  # ends at (0, 0)


def test_grid_samples_by_hand():
    g = GridSpec(accel_min=-1.0, accel_max=1.0, num_accels=3, lat_offset_m=0.5, lat_ramp_s=4.0, lat_keep_s=0.5)
    s = kinematic_grid(straight_hist(), 25, 0.2, g)  # [1, 6, 25, 2]: offsets (-0.5, +0.5) x accels (-1, 0, 1)
    assert s.shape == (1, 6, 25, 2)
    t5 = 5.0
    for j, a in enumerate((-1.0, 0.0, 1.0)):
        assert s[0, j, -1, 1] == pytest.approx(12.0 * t5 + 0.5 * a * t5 ** 2, abs=1e-4)  # along travel
        assert s[0, 3 + j, -1, 1] == pytest.approx(12.0 * t5 + 0.5 * a * t5 ** 2, abs=1e-4)
    # lateral: velocity kept 0.5 s (0.25 m), then the offset reached by 4 s and held
    assert s[0, 0, -1, 0] == pytest.approx(0.25 - 0.5, abs=1e-5)
    assert s[0, 3, -1, 0] == pytest.approx(0.25 + 0.5, abs=1e-5)
    assert s[0, 3, 9, 0] == pytest.approx(0.25 + 0.5 * 0.5, abs=1e-5)  # t = 2 s: smoothstep(0.5) = 0.5


def test_grid_contains_constant_velocity_when_zero_accel_and_offset():
    g = GridSpec(accel_min=-1.0, accel_max=1.0, num_accels=3, lat_offset_m=0.0, lat_keep_s=10.0)
    s = kinematic_grid(straight_hist(), 25, 0.2, g)
    t = 0.2 * np.arange(1, 26)
    cv = np.stack([0.5 * t, 12.0 * t], axis=-1)
    assert np.allclose(s[0, 1], cv, atol=1e-4)


def test_miss_rate_by_hand():
    fut = np.zeros((4, 25, 2))
    samples = np.zeros((4, 2, 25, 2))
    samples[0, :, -1, 0] = [3.0, 1.9]  # best 1.9: hit
    samples[1, :, -1, 0] = [3.0, 2.1]  # best 2.1: miss
    samples[2, :, -1, 0] = [2.0, 5.0]  # exactly 2 m: not a miss (> 2 m is)
    samples[3, :, -1, 1] = [-9.0, 9.0]  # miss
    assert miss_rate(samples, fut) == 0.5


def test_choose_grid_picks_the_truth_generating_candidate():
    rng = np.random.default_rng(0)
    hist = np.repeat(straight_hist(), 50, axis=0)
    truth = GridSpec(accel_min=-3.0, accel_max=2.0, lat_offset_m=1.0)
    samples = kinematic_grid(hist, 25, 0.2, truth)
    fut = samples[np.arange(50), rng.integers(0, truth.k, 50)]
    cands = [GridSpec(), truth, GridSpec(accel_min=-0.5, accel_max=0.5)]
    best, table = choose_grid(hist, fut, 0.2, cands)
    assert best == truth and len(table) == 3 and table[1]["val_minFDE_5s"] == pytest.approx(0.0, abs=1e-5)
