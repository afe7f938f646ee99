"""Know the domain (c2ftp_runtime/domain.py) and the flipped-heading check (plausibility.py,
check_tracks -> check_heading_motion), on tracks whose motion is known by construction: a
straight drive, a circle of radius R at speed v (yaw rate v / R), a car at rest. Torch-free."""
from __future__ import annotations

import numpy as np
import pytest

from c2ftp_runtime import DEFAULT_BUNDLE, InputError, Predictor, ScenePredictor
from c2ftp_runtime.domain import (MOVING_MPS, TRAIN_SPEED_P999_MPS, TRAIN_YAW_RATE_P999_RAD_S, direction,
                                  domain_flags, motion_now, moves_sideways, training_ranges, window_steps, wrap)
from c2ftp_runtime.plausibility import check_heading_motion

DT = 0.2
T_H = np.arange(-15, 1) * DT  # the 16 history times, now = 0


def line(v, angle=np.pi / 2):
    """A history at v m/s along ``angle`` (target frame), ending at the origin: [16, 2]."""
    return np.stack([v * T_H * np.cos(angle), v * T_H * np.sin(angle)], -1)


def arc(r, v, left=True):
    """A history on a circle of radius r at v m/s, heading +y now (left: centre at (-r, 0))."""
    phi = v / r * T_H
    s = 1.0 if left else -1.0
    return np.stack([s * (-r + r * np.cos(phi)), r * np.sin(phi)], -1)


def test_motion_now_known_by_construction():
    h = np.stack([line(10.0), arc(20.0, 8.0), arc(20.0, 8.0, left=False), np.zeros((16, 2))])
    m = motion_now(h, DT)
    # speed: the last second's chord (on the arc 2 R sin(v / 2R) per second, just below v)
    assert m["speed"] == pytest.approx([10.0, 40 * np.sin(0.2), 40 * np.sin(0.2), 0.0])
    assert m["yaw_rate"] == pytest.approx([0.0, 0.4, -0.4, 0.0], abs=1e-12)  # v / R, left positive
    assert m["accel"] == pytest.approx([0.0, 0.0, 0.0, 0.0], abs=1e-12)


def test_domain_flags_yaw_rate_speed_and_heading_against_motion():
    r = 8.0 / (TRAIN_YAW_RATE_P999_RAD_S * 1.2)  # a circle turning 1.2 x the training bound
    r_in = 8.0 / (TRAIN_YAW_RATE_P999_RAD_S * 0.8)
    h = np.stack([line(10.0), arc(r, 8.0), arc(r_in, 8.0), line(TRAIN_SPEED_P999_MPS + 1.0),
                  line(5.0, -np.pi / 2), line(1.0, -np.pi / 2), line(5.0, np.pi / 2 + np.radians(80)),
                  np.zeros((16, 2))])
    f = domain_flags(h)
    assert set(f) == {"yaw_rate", "speed", "heading_vs_motion", "sideways", "any"}
    assert all(v.shape == (8,) for v in f.values())
    assert f["yaw_rate"].tolist() == [False, True, False, False, False, False, False, False]
    assert f["speed"].tolist() == [False, False, False, True, False, False, False, False]
    # backwards at 5 m/s: flagged; at 1 m/s (below MOVING_MPS), or 80 degrees off: not
    assert f["heading_vs_motion"].tolist() == [False, False, False, False, True, False, False, False]
    # 80 degrees off the heading axis moves sideways; straight backwards does not
    assert f["sideways"].tolist() == [False, False, False, False, False, False, True, False]
    assert f["any"].tolist() == [False, True, False, True, True, False, True, False]
    assert MOVING_MPS == 2.0
    with pytest.raises(ValueError, match="expected"):
        domain_flags(np.zeros((2, 5, 2)))


def test_motion_at_another_sample_rate_and_window():
    """dt 0.1 s: the windows are 10 steps (a 1 s chord), the history 31 steps; a 0.5 s window
    reads the last 5 steps. A car at 6 m/s whose last 0.5 s turned sideways at 4 m/s."""
    t = np.arange(-30, 1) * 0.1
    h = np.stack([np.zeros_like(t), 6.0 * t], -1)
    side = h.copy()
    side[-5:] = side[-6] + np.stack([4.0 * 0.1 * np.arange(1, 6), np.zeros(5)], -1)
    side -= side[-1]
    m = motion_now(np.stack([h, side]), 0.1)
    assert m["speed"][0] == pytest.approx(6.0) and m["yaw_rate"][0] == pytest.approx(0.0, abs=1e-12)
    # last second: 0.5 s at 6 m/s ahead, then 0.5 s at 4 m/s aside
    assert m["speed"][1] == pytest.approx(np.hypot(2.0, 3.0))
    assert m["accel"][1] == pytest.approx(np.hypot(2.0, 3.0) - 6.0)
    half = motion_now(np.stack([h, side]), 0.1, window_s=0.5)
    assert half["speed"][1] == pytest.approx(4.0)  # the last 0.5 s alone, per second
    assert half["yaw_rate"][1] == pytest.approx(-np.pi / 2 / 0.5)  # from +y to +x in 0.5 s
    assert half["accel"][1] == pytest.approx((4.0 - 6.0) / 0.5)
    f = domain_flags(np.stack([h, side]), 0.1)
    assert f["sideways"].tolist() == [False, False]  # over 1 s: 2 m aside, 3 m ahead (34 degrees)
    assert moves_sideways(np.stack([h, side]), 0.1).tolist() == [False, False]
    assert moves_sideways(np.stack([h, side])[:, ::2], 0.2).tolist() == [False, False]
    assert window_steps(0.1) == 10 and window_steps(0.2, 0.5) == 2 and window_steps(0.5, 0.2) == 1
    assert window_steps(0.2, 0.2) == 1
    fast = np.stack([np.zeros_like(t), (TRAIN_SPEED_P999_MPS + 1.0) * t], -1)[None]
    assert domain_flags(fast, 0.1)["speed"].tolist() == [True]  # read over 10 steps of 0.1 s
    # reversing 3 m/s a second, then 5 m/s ahead for two: not against its heading now
    rev = np.stack([np.zeros_like(t), np.where(t < -2.0, -10.0 - 3.0 * (t + 2.0), 5.0 * t)], -1)
    assert domain_flags(rev[None], 0.1)["heading_vs_motion"].tolist() == [False]
    assert domain_flags(rev[None, ::2], 0.2)["heading_vs_motion"].tolist() == [False]


def test_exact_boundaries_of_the_flags():
    # each exactly at its bound: speed at the training bound is in range, 2.0 m/s backwards is moving,
    # a motion exactly 90 degrees off the heading is not against it, 0.5 m aside moves sideways
    h = np.stack([line(TRAIN_SPEED_P999_MPS), line(MOVING_MPS, -np.pi / 2), line(5.0, 0.0), line(0.5, 0.0),
                  line(0.4999, 0.0), line(1.0)])
    f = domain_flags(h)
    assert f["speed"].tolist() == [False] * 6
    assert f["heading_vs_motion"].tolist() == [False, True, False, False, False, False]
    assert f["sideways"].tolist() == [False, False, True, True, False, False]
    # a 1.0 m displacement has a direction (MIN_DIRECTION_M inclusive); 0.999 m has none
    d = direction(np.array([[0.0, 1.0], [0.0, 0.999]]))
    assert d[0] == pytest.approx(np.pi / 2) and np.isnan(d[1])
    # the shape rule: 2 windows + 1 steps at least (11 at dt 0.2), 2-D points
    domain_flags(np.zeros((1, 11, 2)))
    for bad in (np.zeros((1, 10, 2)), np.zeros((1, 16, 3)), np.zeros((16, 2))):
        with pytest.raises(ValueError, match=r"expected \[B, T >= 11, 2\]"):
            domain_flags(bad)


def test_heading_against_motion_reads_the_whole_last_second():
    # dt 0.2: reversing 1 m a step, then 6.5 m ahead in the last step: over the last second 2.5 m
    # ahead (not against the heading; the second ending a step earlier was 5 m backwards)
    steps = np.zeros((15, 2))
    steps[:, 1] = -1.0
    steps[-1, 1] = 6.5
    h = np.concatenate([np.zeros((1, 2)), np.cumsum(steps, 0)])
    h -= h[-1]
    assert domain_flags(h[None])["heading_vs_motion"].tolist() == [False]
    # dt 0.1: 0.8 m a step ahead, then 0.2 m a step back for the last 5: 3 m ahead over the second
    t = np.zeros((30, 2))
    t[:, 1] = 0.8
    t[-5:, 1] = -0.2
    h = np.concatenate([np.zeros((1, 2)), np.cumsum(t, 0)])
    h -= h[-1]
    assert domain_flags(h[None], 0.1)["heading_vs_motion"].tolist() == [False]


def test_wrap_into_minus_pi_to_pi():
    assert wrap(np.array([1.5 * np.pi, -1.5 * np.pi, np.pi, 0.25, 5 * np.pi / 2])) == pytest.approx(
        [-0.5 * np.pi, 0.5 * np.pi, -np.pi, 0.25, 0.5 * np.pi])


def test_training_ranges_of_known_histories():
    hs = [np.stack([arc(20.0, 8.0), arc(40.0, 8.0, left=False)]), np.stack([line(12.0), np.zeros((16, 2))])]
    out = training_ranges(hs, q=100)
    assert out["windows"] == 4 and out["yaw_defined"] == 3  # the car at rest has no yaw rate
    assert out["yaw_rate_max_rad_s"] == pytest.approx(0.4) and out["speed_max_mps"] == pytest.approx(12.0)
    # a yaw rate needs both seconds to have a direction: pulling away (still until 1 s ago), stopping
    # (still for the last second), and a car whose last step alone moved (1.2 m in 0.2 s) have none
    pull = np.stack([np.zeros(16), 3.0 * np.maximum(T_H, -1.0)], -1)
    stop = np.stack([np.zeros(16), 3.0 * (np.minimum(T_H, -1.0) + 1.0)], -1)
    step = np.zeros((16, 2))
    step[:-1, 1] = -1.2
    turn = arc(10.0, 6.0)  # 0.6 rad/s, the largest of these
    out = training_ranges([np.stack([pull, stop, step, turn, arc(20.0, 8.0)])], q=100)
    assert out["windows"] == 5 and out["yaw_defined"] == 2
    assert out["yaw_rate_max_rad_s"] == pytest.approx(0.6)
    assert out["speed_max_mps"] == pytest.approx(max(20 * np.sin(0.3), 40 * np.sin(0.2), 3.0))
    # moving 2 s to 1 s ago, standing, then 1.2 m in the last step: both seconds have a direction
    # (the last one read from its own end, not a step earlier); two seconds of exactly 1 m: too
    jump = np.zeros((16, 2))
    jump[:15, 1] = -1.2 - 4.0 * np.clip(10 - np.arange(15), 0, 5) * DT  # 4 m/s from -2 s to -1 s
    assert np.allclose([jump[15, 1] - jump[10, 1], jump[10, 1] - jump[5, 1], jump[14, 1] - jump[9, 1]], [1.2, 4.0, 0.8])
    out = training_ranges([np.stack([jump, line(1.0)])], q=100)
    assert out["yaw_defined"] == 2
    fast = np.stack([np.zeros(31), 5.0 * np.arange(-30, 1) * 0.1], -1)[None]  # dt 0.1: 5 m/s
    assert training_ranges([fast], dt_s=0.1, q=100)["speed_max_mps"] == pytest.approx(5.0)
    q50 = training_ranges([np.stack([turn, arc(20.0, 8.0), line(5.0)])], q=50)
    assert q50["yaw_rate_p50_rad_s"] == pytest.approx(0.4) and q50["speed_p50_mps"] == pytest.approx(20 * np.sin(0.3))


# --- the flipped heading ----------------------------------------------------------------

def drive(v, heading_off_deg, n=16, t0=10.0):
    """Vehicle 7 driving along world +x at v m/s, one row per 0.2 s up to t0 + 3 s, its
    heading_rad ``heading_off_deg`` off its motion; vehicle 8 parked 30 m away, heading +y."""
    t = t0 + np.arange(n) * DT
    rows = {"vehicle_id": np.r_[np.full(n, 7), np.full(n, 8)], "t_s": np.r_[t, t],
            "x_m": np.r_[100.0 + v * (t - t0), np.full(n, 50.0)], "y_m": np.r_[np.full(n, 20.0), np.full(n, 50.0)],
            "heading_rad": np.r_[np.full(n, np.radians(heading_off_deg)), np.full(n, np.pi / 2)]}
    return rows


@pytest.fixture(scope="module")
def predictor():
    return Predictor(DEFAULT_BUNDLE, steps=3, seed=0)


def test_flipped_heading_raises_naming_vehicle_heading_motion_and_expectation(predictor):
    with pytest.raises(InputError) as e:
        predictor.predict_tracks(**drive(10.0, 180.0))
    msg = str(e.value)
    assert "vehicle 7" in msg and "heading 3.142 rad (180.0 deg)" in msg
    assert "180 deg away from its motion" in msg and "(0.000 rad, 0.0 deg, at 10.0 m/s)" in msg
    assert "expected a heading_rad within 90 deg of the direction of travel" in msg
    assert "flipped" in msg and "plausibility=False" in msg


def test_heading_10_deg_off_passes_and_a_standing_car_with_any_heading_passes(predictor):
    out = predictor.predict_tracks(**drive(10.0, 10.0))
    assert out.vehicle_ids.tolist() == [7, 8]
    for h in (90.0, 180.0, 270.0):
        predictor.predict_tracks(**drive(0.0, h))  # at rest: no motion to judge it by
    predictor.predict_tracks(**drive(1.5, 180.0))  # below 2 m/s: not judged


def test_plausibility_false_turns_the_heading_check_off():
    p = Predictor(DEFAULT_BUNDLE, steps=3, seed=0, plausibility=False)
    out = p.predict_tracks(**drive(10.0, 180.0))
    assert out.vehicle_ids.tolist() == [7, 8]


def test_scene_predictor_refuses_a_flipped_tracker_heading(predictor):
    rows = drive(10.0, 135.0)
    sp = ScenePredictor(predictor=predictor)
    for t in np.unique(rows["t_s"]):
        m = rows["t_s"] == t
        sp.update(float(t), rows["vehicle_id"][m], rows["x_m"][m], rows["y_m"][m], heading_rad=rows["heading_rad"][m])
    with pytest.raises(InputError, match=r"vehicle 7: heading 2\.356 rad \(135\.0 deg\).* 135 deg away"):
        sp.predict()


def test_check_heading_motion_edges():
    """91 degrees off at 2.1 m/s: refused; 89 degrees off, or 2.0 m/s: passes; a target whose
    origin matches no row now is not judged."""
    t = np.arange(6) * DT
    vid = np.full(6, 3)

    def call(v, off_deg, origin=None):
        x = v * t
        f = np.array([[np.cos(np.radians(off_deg)), np.sin(np.radians(off_deg))]])
        o = np.array([[x[-1], 0.0]]) if origin is None else np.asarray(origin, float)[None]
        check_heading_motion(vid, t, x, np.zeros(6), o, f)

    with pytest.raises(InputError, match=r"vehicle 3: .* 91 deg away .* at 2\.1 m/s"):
        call(2.1, 91.0)
    call(2.1, 89.0)
    call(2.0, 180.0)
    call(10.0, 180.0, origin=(50.0, 50.0))


def test_check_heading_motion_judges_each_target_by_its_own_row_one_second_back():
    """Three vehicles at once, rows shuffled. Vehicle 1 reversed for 2 s, then drove forward
    for the last second at 5 m/s along its heading: judged by its row 1 s back it passes (its
    first row, 3 s back, would show net backward motion). Vehicle 2 drives at 10 m/s against
    its heading: refused, named. Vehicle 3, flipped too, has rows in the last 0.4 s only (none
    half a window back): not judged. The targets' order decides which refusal is named."""
    t = np.round(np.arange(16) * DT, 1)  # 0 .. 3 s
    x1 = np.where(t <= 2.0, -5.0 * t, -10.0 + 5.0 * (t - 2.0))  # back 2 s, then forward 1 s
    x2 = 10.0 * t
    t3 = t[t >= 2.6]
    vid = np.r_[np.full(16, 1), np.full(16, 2), np.full(t3.size, 3)]
    ts = np.r_[t, t, t3]
    x = np.r_[x1, x2, 10.0 * t3]
    y = np.r_[np.zeros(16), np.full(16, 10.0), np.full(t3.size, 20.0)]
    order = np.random.default_rng(0).permutation(vid.size)
    vid, ts, x, y = vid[order], ts[order], x[order], y[order]
    forward, backward = [1.0, 0.0], [-1.0, 0.0]
    o1, o2, o3 = [x1[-1], 0.0], [x2[-1], 10.0], [30.0, 20.0]
    check_heading_motion(vid, ts, x, y, np.array([o1, o3]), np.array([forward, backward]))
    with pytest.raises(InputError, match=r"vehicle 2: .* 180 deg away .* over the last 1\.0 s .* at 10\.0 m/s"):
        check_heading_motion(vid, ts, x, y, np.array([o1, o3, o2]), np.array([forward, backward, backward]))
    with pytest.raises(InputError, match=r"vehicle 1: .* at 5\.0 m/s"):  # vehicle 1 flipped, named first
        check_heading_motion(vid, ts, x, y, np.array([o1, o2]), np.array([backward, backward]))
