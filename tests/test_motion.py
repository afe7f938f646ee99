"""Motion classes (c2ftp/metrics/motion.py) and the report's by-class metrics on trajectories
known by construction: a straight line, a circle arc of radius R at speed v (its direction
turns v / R rad per second: 5 v / R between the history's last second and the future's), a
car at rest; and the synthetic turning scenes (c2ftp/data/turning.py)."""
from __future__ import annotations

import numpy as np
import pytest

from c2ftp.evaluation.report import aggregate_seeds, build_report, markdown
from c2ftp.metrics.motion import (STANDING, STRAIGHT, TURNING, class_counts, class_metrics, heading_change,
                                  motion_classes)

DT = 0.2
T = np.arange(-15, 26) * DT  # 16 history steps (now = 0) and 25 future ones


def split(traj):
    return traj[:, :16], traj[:, 16:]


def line(v, n=1):
    xy = np.stack([np.zeros_like(T), v * T], -1)
    return split(np.repeat(xy[None], n, 0))


def arc(r, v, left=True):
    phi = v / r * T
    s = 1.0 if left else -1.0
    xy = np.stack([s * (-r + r * np.cos(phi)), r * np.sin(phi)], -1)
    return split(xy[None])


def test_heading_change_of_a_circle_is_five_seconds_of_v_over_r():
    for r, v in ((20.0, 5.0), (50.0, 8.0), (200.0, 10.0)):
        for left in (True, False):
            h, f = arc(r, v, left)
            want = 5 * v / r * (1 if left else -1)  # chord directions at -0.5 s and 4.5 s
            assert heading_change(h, f)[0] == pytest.approx(want, abs=1e-9)


def test_classes_straight_turning_standing_by_construction():
    parts = [line(10.0), arc(100.0, 10.0), arc(200.0, 10.0), arc(15.0, 5.0, left=False), line(0.0)]
    # 5 v / R: 0.5 (turning), 0.25 (below 0.3: straight), 1.67 (turning); at rest: standing
    h = np.concatenate([p[0] for p in parts])
    f = np.concatenate([p[1] for p in parts])
    c = motion_classes(h, f)
    assert c.tolist() == [STRAIGHT, TURNING, STRAIGHT, TURNING, STANDING]
    assert class_counts(c) == {"straight": 2, "turning": 2, "standing": 1}


def test_standing_needs_both_a_slow_history_and_a_future_that_stays():
    h, f = line(0.0, 3)
    f = f.copy()
    f[1, :, 1] = np.linspace(0.1, 0.9, 25)  # creeps 0.9 m: still standing
    f[2, :, 1] = np.linspace(0.2, 5.0, 25)  # starts off: not standing (straight: along +y)
    assert motion_classes(h, f).tolist() == [STANDING, STANDING, STRAIGHT]
    h2, f2 = line(0.4)  # 0.4 m/s (below 0.5) but it goes on 2 m: not standing
    assert motion_classes(h2, f2).tolist() == [STRAIGHT]


def test_a_car_starting_from_rest_into_a_turn_is_turning():
    """Standing in the history (direction: the frame's +y), then driving off to the right."""
    h = np.zeros((1, 16, 2))
    t = np.arange(1, 26) * DT
    f = np.stack([0.5 * t ** 2, 0.3 * t], -1)[None]  # ends heading mostly along +x
    assert motion_classes(h, f).tolist() == [TURNING] and heading_change(h, f)[0] < -0.3


def test_class_metrics_per_class_and_empty_classes():
    h, f = line(10.0, 2)
    c = np.array([STRAIGHT, TURNING])
    smp = np.repeat(f[:, None], 3, 1).copy()
    smp[1, :, :, 0] += 3.0  # the turning window's samples all 3 m off
    m = class_metrics(smp, f, c)
    assert m["standing"] is None and m["straight"]["n"] == 1 and m["turning"]["n"] == 1
    assert m["straight"]["minFDE"] == pytest.approx([0.0] * 5) and m["straight"]["miss_rate_2m"] == 0.0
    assert m["turning"]["minADE"] == pytest.approx([3.0] * 5) and m["turning"]["miss_rate_2m"] == 1.0
    assert class_metrics(f, f, c)["turning"]["minFDE"] == pytest.approx([0.0] * 5)  # one sample [N, T, 2]


def test_report_by_motion_class_beside_the_totals_and_seed_mean():
    parts = [line(10.0), arc(30.0, 8.0), line(0.0)]
    h = np.concatenate([p[0] for p in parts])
    f = np.concatenate([p[1] for p in parts])
    k = 4
    good = np.repeat(f[:, None], k, 1)
    rep = build_report(f, good + 1.0, good, f, h, steps=3, k=k)
    bmc = rep["by_motion_class"]
    assert bmc["counts"] == {"straight": 1, "turning": 1, "standing": 1}
    assert set(bmc["models"]) == {"c2ftp", "c2ftp_coarse", "cv_grid", "ctra_grid", "cv"} == set(rep["models"])
    assert bmc["models"]["c2ftp"]["turning"]["minFDE"] == pytest.approx([np.sqrt(2)] * 5)
    assert bmc["models"]["c2ftp_coarse"]["straight"]["miss_rate_2m"] == 0.0
    assert bmc["models"]["cv"]["straight"]["minFDE"] == pytest.approx([0.0] * 5, abs=1e-5)
    assert bmc["models"]["cv"]["turning"]["minFDE"][-1] > 10  # CV goes straight off the circle
    assert "turning" in bmc["definition"] and "ctra_grid" in rep["miss_rate_2m"]
    assert "by motion class" in markdown(rep) and "| ctra_grid |" in markdown(rep)
    other = build_report(f, good + 3.0, good, f, h, steps=3, k=k)
    both = aggregate_seeds([rep, other], [0, 1])
    t = both["by_motion_class"]["models"]["c2ftp"]["turning"]
    assert t["minFDE"] == pytest.approx([(np.sqrt(2) + np.sqrt(18)) / 2] * 5)
    assert t["minFDE_5s_per_run"] == pytest.approx([np.sqrt(2), np.sqrt(18)]) and t["miss_rate_2m"] == 0.5


def test_synthetic_turning_set_is_known_by_construction():
    from c2ftp.data.turning import FOLLOW_GAP_M, turning_set
    s, meta = turning_set()
    n = len(s)
    assert s.hist.shape == (n, 16, 2) and s.fut.shape == (n, 25, 2) and s.nbrs.shape == (n, 39, 16, 2)
    assert s.nbrs_mask.shape == (n, 39) and all(len(v) == n for v in meta.values())
    assert np.abs(s.hist[:, -1]).max() < 1e-9  # the target frame: the target now at the origin
    c = motion_classes(s.hist, s.fut)
    kind = meta["kind"]
    assert np.all(c[np.isin(kind, ("circle", "turn90", "uturn"))] == TURNING)
    assert np.all(c[kind == "straight"] == STRAIGHT) and np.all(c[kind == "standing"] == STANDING)
    for i in np.flatnonzero(kind == "circle"):  # on the circle of radius R, centre R to the side
        r, sgn = meta["radius_m"][i], (1 if meta["side"][i] == "left" else -1)
        xy = np.concatenate([s.hist[i], s.fut[i]])
        assert np.hypot(xy[:, 0] + sgn * r, xy[:, 1]) == pytest.approx(np.full(41, r), abs=1e-4)
        step = np.linalg.norm(np.diff(xy, axis=0), axis=-1)  # chord of an arc of v dt
        v = meta["speed_mps"][i]
        assert step == pytest.approx(np.full(40, 2 * r * np.sin(v * DT / (2 * r))), abs=1e-4)
    # a 90-degree turn ends heading sideways (when its arc is over 4 s after now): the future's
    # last second along -x (left) / +x (right), less what it had turned by now (frame: the tangent now)
    done = np.pi / 2 * meta["radius_m"] / np.maximum(meta["speed_mps"], 1e-9) + meta["offset_s"] <= 4.0
    assert (done & (kind == "turn90")).sum() >= 10
    for i in np.flatnonzero((kind == "turn90") & done):
        d = s.fut[i, -1] - s.fut[i, -6]
        sgn = 1 if meta["side"][i] == "left" else -1
        turned = max(0.0, -meta["offset_s"][i]) * meta["speed_mps"][i] / meta["radius_m"][i]
        want = np.pi / 2 + sgn * (np.pi / 2 - turned)
        assert d / np.linalg.norm(d) == pytest.approx([np.cos(want), np.sin(want)], abs=1e-5)
        if meta["offset_s"][i] >= 0:  # the approach is straight along +y
            assert np.allclose(s.hist[i, :, 0], 0.0, atol=1e-5)
    # the straight controls: the follower FOLLOW_GAP_M behind in the own lane
    for i in np.flatnonzero(kind == "straight"):
        (cell,) = np.flatnonzero(s.nbrs_mask[i])
        assert s.nbrs[i, cell, -1] == pytest.approx([0.0, -FOLLOW_GAP_M], abs=1e-6) and 13 <= cell < 26


def test_turning_windows_of_a_split_are_its_turning_class():
    from c2ftp.data.samples import SampleSet
    from c2ftp.data.turning import turning_set, turning_windows
    s, meta = turning_set()
    t = turning_windows(s)
    assert len(t) == int(np.isin(meta["kind"], ("circle", "turn90", "uturn")).sum())
    assert np.all(motion_classes(t.hist, t.fut) == TURNING) and isinstance(t, SampleSet)
    assert set(t.recording) == set(s.recording[motion_classes(s.hist, s.fut) == TURNING])
