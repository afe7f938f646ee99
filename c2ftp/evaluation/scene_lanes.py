"""Each prepared window's lane paths, from the CommonRoad scene it was cut from (issue 37): what
the runtime's lane paths rule (c2ftp_runtime/lane_paths.py) would get from the car's map at
that moment, for scoring windows with the map (benchmarks/turning.py --lane-paths,
`c2ftp evaluate --lane-paths`).

1. The window's scene: the file whose scene name (c2ftp.data.commonroad.scene_name) is the
   window's ``recording``; windows of other recordings get None.
2. The target now: the reader's row (read_commonroad) of the window's ``vehicle_id`` at its
   ``t_s`` (the same time to 1 us; else None): position, and the heading the featurizer took
   the frame from (the lanelet direction, docs/FRAMES.md).
3. The frame check: the target's track over the history, moved into that frame
   (frames.to_frame), must give the window's own history back within FRAME_TOL_M; a window
   whose frame does not match gets None (counted, never silently used).
4. Its paths: LaneMap.paths at that position and heading (the lanelet containing it, every
   successor branch), moved into the target frame; [] where it is in no lanelet.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from c2ftp.data.commonroad import PATTERNS, LaneMap, _lanelets, _root, read_commonroad, scene_name
from c2ftp.data.paths import expand_files
from c2ftp.data.samples import SampleSet
from c2ftp_runtime.featurize import DEFAULT_SPEC
from c2ftp_runtime.frames import forward_from_heading, to_frame

FRAME_TOL_M = 0.01  # rule 3


def scene_files(files) -> dict[str, Path]:
    """{scene name: file} of CommonRoad XML files (directories expand as the reader's do)."""
    return {scene_name(_root(f), f): Path(f) for f in expand_files("commonroad", PATTERNS, files)}


def window_lane_paths(s: SampleSet, files) -> tuple[list, dict]:
    """Rules 1-4 for every window of ``s`` -> ([len(s)] entries: None, or a list of target-frame
    polylines [P, 2]), counts {"windows", "in_scenes", "frame_mismatch", "with_paths"}."""
    spec = DEFAULT_SPEC
    scenes = scene_files(files)
    out: list = [None] * len(s)
    counts = {"windows": len(s), "in_scenes": 0, "frame_mismatch": 0, "with_paths": 0}
    back = np.arange(spec.num_hist_steps - 1, -1, -1) * spec.dt_s
    for rec in np.unique(s.recording):
        f = scenes.get(str(rec))
        if f is None:
            continue
        lanes = LaneMap(_lanelets(_root(f), f))
        tab = read_commonroad(f)
        here = []  # (window, x, y, heading, forward) of the windows whose frame matched
        for i in np.flatnonzero(s.recording == rec):
            vid, t = int(s.vehicle_id[i]), float(s.t_s[i])
            mv = np.flatnonzero(tab.vehicle_id == vid)
            if not mv.size:
                continue
            tv = tab.t_s[mv]
            k = int(np.argmin(np.abs(tv - t)))
            if abs(tv[k] - t) > 1e-6:
                continue
            counts["in_scenes"] += 1
            x, y, h = float(tab.x_m[mv[k]]), float(tab.y_m[mv[k]]), float(tab.heading_rad[mv[k]])
            fx, fy = (float(v[0]) for v in forward_from_heading(np.array([h])))
            hx, hy = np.interp(t - back, tv, tab.x_m[mv]), np.interp(t - back, tv, tab.y_m[mv])
            lx, ly = to_frame(x, y, fx, fy, hx, hy)
            if np.abs(np.stack([lx, ly], -1) - s.hist[i]).max() > FRAME_TOL_M:
                counts["frame_mismatch"] += 1
                continue
            here.append((i, x, y, h, fx, fy))
        if not here:
            continue
        _, xs, ys, hs, _, _ = (np.array(c) for c in zip(*here))
        for (i, x, y, _, fx, fy), ps in zip(here, lanes.paths_many(xs, ys, hs)):  # rule 4, one lookup pass
            out[i] = [np.stack(to_frame(x, y, fx, fy, p[:, 0], p[:, 1]), -1) for p in ps]
            counts["with_paths"] += bool(out[i])
    return out, counts
