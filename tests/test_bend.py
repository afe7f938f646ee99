"""The bend transform (c2ftp/data/augment.py, rules (1)-(3)): known-by-construction geometry."""
from __future__ import annotations

import numpy as np
import pytest

from c2ftp.data.augment import BEND_MIN_RADIUS_M, Augment, bend, bend_curvature

ALL = 100.0  # rad: a bend that never ends within a sample
from c2ftp_runtime.featurize import DEFAULT_SPEC as SPEC


def straight(v=10.0, x=0.0):
    """A target (or neighbour at lateral x) at v m/s along +y: hist [16, 2] ending at y = 0, fut [25, 2]."""
    th = np.arange(-15, 1) * SPEC.dt_s
    tf = np.arange(1, 26) * SPEC.dt_s
    return (np.stack([np.full(16, x), v * th], -1).astype(np.float32),
            np.stack([np.full(25, x), v * tf], -1).astype(np.float32))


def scene(v=10.0, nbr_x=3.7, nbr_dy=8.0):
    h, f = straight(v)
    nbrs = np.zeros((1, SPEC.num_cells, 16, 2), np.float32)
    mask = np.zeros((1, SPEC.num_cells), bool)
    col, row = 2, SPEC.grid_rows // 2 + int(np.floor(nbr_dy / SPEC.cell_m + 0.5))
    nh, _ = straight(v, nbr_x)
    nbrs[0, col * SPEC.grid_rows + row] = nh + np.array([0, nbr_dy], np.float32)
    mask[0, col * SPEC.grid_rows + row] = True
    return h[None], f[None], nbrs, mask


def test_the_target_rides_the_circle_at_its_own_speed():
    h, f, nb, m = scene()
    R = 50.0
    bh, bf, _, _ = bend(h, f, nb, m, np.array([1.0 / R]), np.array([-1000.0]), np.array([ALL]))  # left, all along
    centre = np.array([-R, 0.0])
    for a in (bh[0], bf[0]):
        assert np.allclose(np.linalg.norm(a - centre, axis=-1), R, atol=1e-3)  # on the circle
    # arc length between steps = 10 m/s x 0.2 s = 2 m; chord = 2 R sin(1 / R)
    steps = np.linalg.norm(np.diff(bf[0], axis=0), axis=-1)
    assert np.allclose(steps, 2 * R * np.sin(2.0 / (2 * R)), atol=1e-4)
    assert np.allclose(bh[0, -1], 0.0) and bf[0, 0, 0] < 0  # now at the origin, turning left
    # 5 s at 10 m/s on R = 50: heading turned 50 / 50 = 1 rad
    d = bf[0, -1] - bf[0, -2]
    assert np.arctan2(-d[0], d[1]) == pytest.approx(1.0 - 1.0 / 50, abs=2e-3)  # the last chord's middle: 0.98 rad


def test_right_is_the_mirror_of_left_and_zero_curvature_is_identity():
    h, f, nb, m = scene()
    lh, lf, _, _ = bend(h, f, nb, m, np.array([0.02]), np.array([5.0]), np.array([1.0]))
    rh, rf, _, _ = bend(h, f, nb, m, np.array([-0.02]), np.array([5.0]), np.array([1.0]))
    assert np.allclose(lf * [-1, 1], rf, atol=1e-5) and np.allclose(lh * [-1, 1], rh, atol=1e-5)
    same = bend(h, f, nb, m, np.array([0.0]), np.array([-7.0]), np.array([1.0]))
    for a, b in zip(same, (h, f, nb, m)):
        assert np.array_equal(a, b)


def test_a_neighbour_keeps_its_lane_offset_and_its_cell():
    h, f, nb, m = scene(nbr_x=3.7, nbr_dy=8.0)
    R = 40.0
    _, _, bnb, bm = bend(h, f, nb, m, np.array([1.0 / R]), np.array([-1000.0]), np.array([ALL]))
    (cell,) = np.flatnonzero(bm[0])
    assert cell // SPEC.grid_rows == 2  # still the right lane
    p = bnb[0, cell]
    assert np.allclose(np.linalg.norm(p - [-R, 0], axis=-1), R + 3.7, atol=1e-3)  # on its own lane's circle
    # its present point: arc angle 8 / 40 on radius 43.7 -> dy = 43.7 sin(0.2)
    assert p[-1, 1] == pytest.approx(43.7 * np.sin(0.2), abs=1e-3)
    assert cell % SPEC.grid_rows == SPEC.grid_rows // 2 + int(np.floor(43.7 * np.sin(0.2) / SPEC.cell_m + 0.5))


def test_the_radius_fits_the_speed_and_standing_cars_stay_straight():
    fast, _ = straight(20.0)
    slow, _ = straight(1.0)
    k = bend_curvature(np.stack([fast, slow, fast]), np.array([2.0, 2.0, 50.0]), np.array([1.0, 1.0, -1.0]))
    assert k[0] == pytest.approx(2.0 / 400)  # a = v^2 / R
    assert k[1] == 0.0  # 1 m/s: not bent
    assert k[2] == pytest.approx(-1.0 / BEND_MIN_RADIUS_M)  # capped, sign kept


def test_augment_bends_only_the_drawn_share():
    import torch
    from c2ftp.data.batches import Batch
    h, f, nb, m = scene()
    n = 400
    batch = Batch(*(torch.from_numpy(np.repeat(a, n, 0)) for a in (h, f, nb, m)),
                  torch.zeros(n, dtype=torch.int64), torch.zeros(n, dtype=torch.int64))
    out = Augment(bend_p=0.5)(batch, np.random.default_rng(0))
    moved = np.abs(out.fut.numpy()[:, -1, 0]) > 1e-3
    assert 0.4 < moved.mean() < 0.6
    assert np.array_equal(out.fut.numpy()[~moved], np.repeat(f, n, 0)[~moved])
    assert (out.fut.numpy()[moved, -1, 0] < 0).any() and (out.fut.numpy()[moved, -1, 0] > 0).any()  # both ways
    assert Augment().active is False and Augment(bend_p=0.1).active
    assert np.allclose(out.hist.numpy()[:, -1], 0.0, atol=1e-4)  # every sample still in its target's frame


def test_a_ninety_degree_turn_ahead_leaves_the_history_straight():
    h, f, nb, m = scene(v=10.0)
    R = 20.0
    bh, bf, _, _ = bend(h, f, nb, m, np.array([-1.0 / R]), np.array([10.0]), np.array([np.pi / 2]))  # right, 10 m ahead
    assert np.array_equal(bh, h)  # the history lies before the bend
    assert np.allclose(bf[0, :5], f[0, :5], atol=1e-5)  # straight for the first 10 m (1 s)
    # 50 m of future: 10 m straight, pi/2 * 20 = 31.4 m of arc, then 8.6 m straight along +x
    end = np.array([R + (50 - 10 - np.pi / 2 * R), 10 + R])
    assert np.allclose(bf[0, -1], end, atol=1e-3)
    d = bf[0, -1] - bf[0, -2]
    assert np.allclose(d / np.linalg.norm(d), [1.0, 0.0], atol=1e-6)  # heading east after the turn


def test_a_bend_begun_in_the_past_is_seen_in_the_targets_frame():
    h, f, nb, m = scene(v=10.0)
    R = 30.0
    bh, bf, _, _ = bend(h, f, nb, m, np.array([1.0 / R]), np.array([-20.0]), np.array([ALL]))  # left, began 2 s ago
    assert np.allclose(bh[0, -1], 0.0, atol=1e-5)  # the target now at the origin
    d = bf[0, 0] - bh[0, -1]
    assert np.arctan2(-d[0], d[1]) == pytest.approx(1.0 / R, abs=1e-3)  # heading +y: half the 2 m chord's turn
    # the history: 10 m straight then 20 m of arc, all on the circle through the origin with centre (-R, 0)
    assert np.allclose(np.linalg.norm(bh[0, -11:] - [-R, 0], axis=-1), R, atol=1e-3)
    assert np.allclose(np.linalg.norm(bf[0] - [-R, 0], axis=-1), R, atol=1e-3)


@pytest.mark.parametrize("v", [10.0, 20.0])
def test_a_minimum_yaw_rate_makes_every_bend_turn_visibly(v):
    """bend_min_yaw_rate_rad_s: every bent target's future turns at >= that yaw rate (the lateral
    acceleration raised to v x rate, within the range's top: 0.1 rad/s needs 1 / 2 m/s^2 at
    10 / 20 m/s); without it, low draws turn at a / v (0.5 m/s^2 at 20 m/s: 0.025 rad/s)."""
    import torch
    from c2ftp.data.batches import Batch
    h, f, nb, m = scene(v=v)
    n = 300
    batch = Batch(*(torch.from_numpy(np.repeat(a, n, 0)) for a in (h, f, nb, m)),
                  torch.zeros(n, dtype=torch.int64), torch.zeros(n, dtype=torch.int64))

    def yaw_rates(aug):
        fut = aug(batch, np.random.default_rng(1)).fut.numpy().astype(np.float64)
        d = np.diff(fut[:, :6], axis=1)  # the first second of future: on the arc (the bend began 2-3 s ago)
        turn = np.diff(np.unwrap(np.arctan2(d[..., 1], d[..., 0]), axis=1), axis=1)
        return np.abs(turn).mean(1) / SPEC.dt_s

    kw = dict(bend_p=1.0, bend_start_s=(-3.0, -2.0), bend_angle_rad=(ALL, ALL))
    with_min = yaw_rates(Augment(**kw, bend_min_yaw_rate_rad_s=0.1))
    assert with_min.min() >= 0.1 - 1e-3 and with_min.max() <= 3.0 / v + 1e-3
    assert yaw_rates(Augment(**kw)).min() < 0.6 / v
