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


def test_grid_velocity_is_the_mean_over_the_last_second_at_any_dt():
    """The history speeds up from 8 to 12 m/s 1.5 s before the present: the last second's
    mean velocity (not the last two seconds') sets every sample; at dt 0.3 s the last second
    is 3 steps, 0.9 s."""
    dt = 0.3
    t = dt * (np.arange(16) - 15)
    vy = np.where(t > -1.5, 12.0, 8.0)
    y = np.concatenate([[0.0], np.cumsum(vy[1:] * dt)])
    y -= y[-1]
    hist = np.stack([np.zeros(16), y], axis=-1)[None].astype(np.float32)
    g = GridSpec(accel_min=0.0, accel_max=0.0, num_accels=1, lat_offset_m=0.0)
    s = kinematic_grid(hist, 10, dt, g)
    assert s.dtype == np.float32 and s.shape == (1, 2, 10, 2)
    assert s[0, 0, :, 1] == pytest.approx(12.0 * dt * np.arange(1, 11), abs=1e-4)


def test_grid_spec_to_dict_has_every_field_and_k():
    g = GridSpec(accel_min=-2.0, num_accels=4)
    assert g.to_dict() == {"accel_min": -2.0, "accel_max": 1.0, "num_accels": 4, "lat_offset_m": 0.5,
                           "lat_ramp_s": 4.0, "lat_keep_s": 0.5, "k": 8}


def test_miss_rate_is_measured_at_the_last_step_of_a_moving_truth():
    fut = np.zeros((2, 25, 2))
    fut[:, :, 1] = 3.0 * np.arange(1, 26)  # 75 m ahead at the end
    samples = np.repeat(fut[:, None], 2, axis=1)
    samples[0, :, -1, 1] += [2.5, 1.5]  # best 1.5 m off at the end: hit
    samples[1, :, -1, 1] += [2.5, -2.5]  # 2.5 m: miss; every earlier step exact
    assert miss_rate(samples, fut) == 0.5
    assert miss_rate(samples, fut, threshold_m=3.0) == 0.0


def test_choose_grid_scores_minade_plus_minfde_at_5s_and_tables_every_candidate():
    """Three candidates on one future (straight, 0.8 m/s^2) where the 5 s score's choice (the
    first: on the truth along travel, 2 m aside by 2 s) differs from a choice by 2 s or 4 s
    minADE or minFDE (the second, of smaller lateral error early): the chosen candidate is the
    least minADE@5s + minFDE@5s (computed here with min_ade_fde), and the table holds each
    candidate's fields and its 5 s values."""
    from c2ftp.metrics.trajectory import min_ade_fde
    hist = straight_hist(vx=0.0)
    t = 0.2 * np.arange(1, 26)
    fut = np.stack([0 * t, 12.0 * t + 0.4 * t ** 2], axis=-1)[None]
    cands = [GridSpec(accel_min=0.8, accel_max=0.8, num_accels=3, lat_offset_m=2.0, lat_ramp_s=2.0),
             GridSpec(accel_min=-1.0, accel_max=1.0, num_accels=3, lat_offset_m=1.0, lat_ramp_s=4.0),
             GridSpec(accel_min=-1.0, accel_max=1.5, num_accels=1, lat_offset_m=0.3, lat_ramp_s=4.0)]
    best, table = choose_grid(hist, fut, 0.2, cands)
    scores = [min_ade_fde(kinematic_grid(hist, 25, 0.2, g), fut) for g in cands]
    assert best == cands[0]
    assert scores[0][0][-1] + scores[0][1][-1] == pytest.approx(1.64 + 2.0, abs=1e-5)  # ADE 1.64, FDE 2 m aside
    for a_h, f_h in ((1, -1), (-2, -1), (-1, 1), (-1, -2)):  # other horizons would choose another grid
        assert int(np.argmin([a[a_h] + f[f_h] for a, f in scores])) != 0
    assert len(table) == 3
    for row, g, (a, f) in zip(table, cands, scores):
        assert row == dict(g.to_dict(), val_minADE_5s=pytest.approx(a[-1]), val_minFDE_5s=pytest.approx(f[-1]))
