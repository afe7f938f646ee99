"""Synthetic turning scenes, known by construction, as SampleSet windows (target frame).

Each scene is a path of straight lines and circular arcs driven at a constant speed v; the
tracks (the target, vehicle 1, and a follower 20 m of path behind it, vehicle 2, both in lane
1 with the path tangent as heading_rad, like a map's lane direction) go through the data
pipeline's own featurizer (samples.build_recording, docs/FRAMES.md), so the history, the
neighbours and the future are in the target's frame exactly as for real data. One window per
scene, its prediction time t = 3 s (the first with a full 3 s history):

- ``circle``: a circle of radius R, left or right (the heading turns v / R rad per second);
- ``turn90``: straight, a 90-degree arc of radius R, straight, with the arc entered
  ``offset_s`` after t (negative: the turn began before t);
- ``uturn``: the same with a 180-degree arc;
- ``straight`` and ``standing`` controls (a straight road at v; a car at rest).

``turning_set()`` -> (SampleSet, meta {name: [N] array}: kind, radius_m, speed_mps, side
("left" / "right" / ""), offset_s). ``turning_windows(s)``: the real turning test set, the
windows of a prepared split (e.g. data/mona/test.npz) whose motion class is turning.
"""
from __future__ import annotations

import numpy as np

from c2ftp_runtime.featurize import DEFAULT_SPEC

from .samples import SampleSet, build_recording

FOLLOW_GAP_M = 20.0
T_NOW_S = 3.0
OFFSETS_S = (-1.0, 0.0, 1.0, 2.0, 3.0)
MAX_LAT_ACCEL = 4.0  # m/s^2: (R, v) pairs above it are left out (no driver turns that hard)


def path_points(segments, s, start_xy=(0.0, 0.0), start_heading=np.pi / 2):
    """Positions and headings at arc lengths s [M] along a path of segments (("line", length)
    or ("arc", radius, signed angle: + left / counter-clockwise)), from start_xy heading
    start_heading; before 0 and beyond the end the path goes on straight."""
    s = np.asarray(s, np.float64)
    x = np.full(s.shape, float(start_xy[0]))
    y = np.full(s.shape, float(start_xy[1]))
    h = np.full(s.shape, float(start_heading))
    # before the start: straight backwards
    before = s < 0
    x[before] += s[before] * np.cos(start_heading)
    y[before] += s[before] * np.sin(start_heading)
    px, py, ph, s0 = float(start_xy[0]), float(start_xy[1]), float(start_heading), 0.0
    for seg in list(segments) + [("line", np.inf)]:
        length = seg[1] if seg[0] == "line" else abs(seg[1] * seg[2])
        u = np.clip(s - s0, 0.0, length)
        sel = s >= s0
        if seg[0] == "line":
            ex, ey, eh = px + u * np.cos(ph), py + u * np.sin(ph), np.full(s.shape, ph)
        else:
            r, ang = float(seg[1]), float(seg[2])
            sgn = np.sign(ang)
            dth = sgn * u / r
            # centre to the left (+) or right (-) of travel
            cx, cy = px - sgn * r * np.sin(ph), py + sgn * r * np.cos(ph)
            eh = ph + dth
            ex, ey = cx + sgn * r * np.sin(eh), cy - sgn * r * np.cos(eh)
        x, y, h = np.where(sel, ex, x), np.where(sel, ey, y), np.where(sel, eh, h)
        if not np.isfinite(length):
            break
        if seg[0] == "line":
            px, py = px + length * np.cos(ph), py + length * np.sin(ph)
        else:
            r, ang = float(seg[1]), float(seg[2])
            sgn = np.sign(ang)
            cx, cy = px - sgn * r * np.sin(ph), py + sgn * r * np.cos(ph)
            ph = ph + ang
            px, py = cx + sgn * r * np.sin(ph), cy - sgn * r * np.cos(ph)
        s0 += length
    return x, y, h


def scene_window(name: str, segments, speed: float, s_now: float, follower: bool = True) -> SampleSet:
    """The window at T_NOW_S of a vehicle at ``speed`` on the path, at arc length ``s_now`` then."""
    spec = DEFAULT_SPEC
    n = spec.num_hist_steps + spec.num_fut_steps
    t = np.arange(n) * spec.dt_s
    rows = []
    for vid, gap in ((1, 0.0), (2, FOLLOW_GAP_M)) if follower else ((1, 0.0),):
        s = s_now - gap + speed * (t - T_NOW_S)
        x, y, h = path_points(segments, s)
        rows.append((np.full(n, vid), t, x, y, h))
    vid, ts, x, y, h = (np.concatenate(c) for c in zip(*rows))
    out = build_recording(name, vid.astype(np.int64), ts, x, y, np.ones(vid.size, np.int64), spec, heading_rad=h)
    keep = (out.vehicle_id == 1) & (np.abs(out.t_s - T_NOW_S) < 1e-6)
    return out.subset(np.flatnonzero(keep))


def turning_windows(s: SampleSet) -> SampleSet:
    """The windows of ``s`` whose motion class (c2ftp.metrics.motion) is turning, in order."""
    from c2ftp.metrics.motion import TURNING, motion_classes
    return s.subset(np.flatnonzero(motion_classes(s.hist, s.fut, DEFAULT_SPEC.dt_s) == TURNING))


def turning_set(follower: bool = True) -> tuple[SampleSet, dict]:
    """Every synthetic scene's window (module docstring) -> (SampleSet, meta)."""
    parts, meta = [], []

    def add(kind, segments, v, s_now, radius=0.0, side="", offset=0.0):
        name = f"synthetic/{kind}/R{radius:g}/v{v:g}/{side or '-'}/{offset:+g}s"
        parts.append(scene_window(name, segments, v, s_now, follower))
        meta.append((kind, radius, v, side, offset))

    for r in (15.0, 25.0, 40.0, 60.0):
        for v in (5.0, 8.0, 12.0):
            if v * v / r > MAX_LAT_ACCEL:
                continue
            for side, sgn in (("left", 1), ("right", -1)):
                add("circle", [("arc", r, sgn * 4 * np.pi)], v, 60.0, r, side)
    approach = 80.0
    for kind, turn, radii, speeds in (("turn90", np.pi / 2, (10.0, 15.0, 20.0), (4.0, 6.0, 8.0)),
                                      ("uturn", np.pi, (5.0, 8.0), (3.0, 4.0, 5.0))):
        for r in radii:
            for v in speeds:
                if v * v / r > MAX_LAT_ACCEL:
                    continue
                for side, sgn in (("left", 1), ("right", -1)):
                    segs = [("line", approach), ("arc", r, sgn * turn), ("line", 100.0)]
                    for off in OFFSETS_S:
                        add(kind, segs, v, approach - v * off, r, side, off)
    for v in (5.0, 10.0, 15.0):
        add("straight", [("line", 300.0)], v, 100.0)
    add("standing", [("line", 300.0)], 0.0, 100.0)
    s = SampleSet.concat(parts)
    cols = list(zip(*meta))
    return s, {"kind": np.array(cols[0]), "radius_m": np.array(cols[1], float), "speed_mps": np.array(cols[2], float),
               "side": np.array(cols[3]), "offset_s": np.array(cols[4], float)}
