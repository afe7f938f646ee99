"""Know the domain (c2ftp_runtime/domain.py) and the flipped-heading check (plausibility.py,
check_tracks -> check_heading_motion), on tracks whose motion is known by construction: a
straight drive, a circle of radius R at speed v (yaw rate v / R), a car at rest. Torch-free."""
from __future__ import annotations

import numpy as np
import pytest

from c2ftp_runtime import DEFAULT_BUNDLE, InputError, Predictor, ScenePredictor
from c2ftp_runtime.domain import (MOVING_MPS, TRAIN_SPEED_P999_MPS, TRAIN_YAW_RATE_P999_RAD_S, domain_flags,
                                  motion_now, training_ranges)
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


def test_training_ranges_of_known_histories():
    hs = [np.stack([arc(20.0, 8.0), arc(40.0, 8.0, left=False)]), np.stack([line(12.0), np.zeros((16, 2))])]
    out = training_ranges(hs, q=100)
    assert out["windows"] == 4 and out["yaw_defined"] == 3  # the car at rest has no yaw rate
    assert out["yaw_rate_max_rad_s"] == pytest.approx(0.4) and out["speed_max_mps"] == pytest.approx(12.0)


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
