"""Unit and frame sanity of model inputs: refuse what is almost surely feet, a world frame
or a wrong sample rate, naming the likely cause (``Predictor(..., plausibility=False)`` or
``--no-plausibility`` turn it off).

Bounds, in the target frame at dt = 0.2 s (the bundle's feature spec):
- the target's last history step is its position now, (0, 0): otherwise the history is not
  relative to the target (a world / road frame);
- no history step longer than MAX_STEP_M (20 m per 0.2 s = 100 m/s): feet, or samples
  further apart than dt;
- the speed over the last second at most MAX_SPEED_MPS (90 m/s): the same causes;
- an occupied cell's neighbour must be near its cell now (|dy| within the grid's range plus
  a cell, |dx| at most MAX_NBR_DX_M): neighbours not in the target's frame, or feet;
- over a call with at least MIN_ADJACENT neighbours in the adjacent lanes, their median
  |dx| at most MAX_MEDIAN_ADJACENT_DX_M (a lane is ~3.7 m; 12 ft reads as 12): feet.
Raw tracks (``check_tracks``): no vehicle faster than MAX_SPEED_MPS between its rows, and
(where rows carry lane ids) the lane width implied by the lateral offsets in the targets'
frames and the lane differences (the lower quartile of |x'| / |lane difference| over the rows
within LANE_CHECK_RANGE_M along travel and LANE_CHECK_MAX_LANES lanes aside) at most
MAX_LANE_WIDTH_M; and (given the targets' frames) no target moving faster than
FLIP_MIN_SPEED_MPS over the last second in a direction more than FLIP_MAX_OFF_DEG from its
frame's direction of travel: that direction is the tracker's / map's ``heading_rad`` when one
is given (a motion-derived direction always lies within it), so this refuses a flipped
heading (pointing backwards, the target's history and future would be mirrored). Real NGSIM,
CommonRoad and MONA tracks pass (tests run them on the shared data).
"""
from __future__ import annotations

import numpy as np

from .errors import InputError
from .featurize import FeatureSpec

MAX_STEP_M = 20.0
MAX_SPEED_MPS = 90.0
ORIGIN_TOL_M = 1e-3
MAX_NBR_DX_M = 40.0  # CommonRoad lane assignment puts real neighbours up to ~20 m aside
MAX_MEDIAN_ADJACENT_DX_M = 8.0  # real batches of 64: at most 5.6 m (NGSIM), 4.3 m (CommonRoad)
MIN_ADJACENT = 8
MAX_LANE_WIDTH_M = 7.0
# the lane-width check reads the rows within this far along the target's travel and lanes aside
LANE_CHECK_RANGE_M = 60.0
LANE_CHECK_MAX_LANES = 2
LANE_WIDTH_QUANTILE = 0.25
# a target at least this fast over the last HEADING_CHECK_WINDOW_S whose frame direction (its
# heading_rad) is more than FLIP_MAX_OFF_DEG from that motion: a flipped heading
FLIP_MIN_SPEED_MPS = 2.0
FLIP_MAX_OFF_DEG = 90.0
HEADING_CHECK_WINDOW_S = 1.0


def _first(bad: np.ndarray) -> tuple[int, ...]:
    return tuple(int(i) for i in np.argwhere(bad)[0])


def check_inputs(hist: np.ndarray, nbrs: np.ndarray, nbrs_mask: np.ndarray, spec: FeatureSpec) -> None:
    """Raise InputError for the first implausible target (hist [B,T,2], nbrs [B,C,T,2])."""
    dt = spec.dt_s
    off = np.abs(hist[:, -1]).max(axis=1)
    if np.any(off > ORIGIN_TOL_M):
        (i,) = _first(off > ORIGIN_TOL_M)
        x, y = (float(v) for v in hist[i, -1])
        raise InputError(f"hist of target {i}: last step at ({x:.3f}, {y:.3f}) m; expected (0, 0), the target's "
                         "position now (the target frame); likely cause: positions in a world or road frame "
                         "(use predict_tracks for raw tracks), or plausibility=False to skip this check")
    step = np.linalg.norm(np.diff(hist, axis=1), axis=-1)  # [B, T-1]
    if np.any(step > MAX_STEP_M):
        i, j = _first(step > MAX_STEP_M)
        raise InputError(f"hist of target {i}: step {j} -> {j + 1} is {float(step[i, j]):.1f} m in {dt} s; expected "
                         f"at most {MAX_STEP_M:.0f} m; likely cause: feet instead of metres, or samples further "
                         f"apart than {dt} s (plausibility=False skips this check)")
    n_last = max(1, int(round(1.0 / dt)))
    speed = np.linalg.norm(hist[:, -1] - hist[:, -1 - n_last], axis=-1) / (n_last * dt)
    if np.any(speed > MAX_SPEED_MPS):
        (i,) = _first(speed > MAX_SPEED_MPS)
        raise InputError(f"hist of target {i}: {float(speed[i]):.1f} m/s over the last second; expected at most "
                         f"{MAX_SPEED_MPS:.0f} m/s; likely cause: feet instead of metres, or samples further apart "
                         f"than {dt} s (plausibility=False skips this check)")
    if not nbrs_mask.any():
        return
    occupied = np.argwhere(nbrs_mask)  # [N, 2] (target, cell), row-major: the first hit is _first's
    tracks = nbrs[nbrs_mask]  # [N, T, 2]: only occupied cells are judged
    nstep = np.linalg.norm(np.diff(tracks, axis=1), axis=-1).max(axis=1)  # [N]
    if np.any(nstep > MAX_STEP_M):
        n = int(np.argmax(nstep > MAX_STEP_M))
        i, c = (int(v) for v in occupied[n])
        raise InputError(f"nbrs of target {i}, cell {c}: a step of {float(nstep[n]):.1f} m in {dt} s; expected at "
                         f"most {MAX_STEP_M:.0f} m; likely cause: feet instead of metres, or samples further apart "
                         f"than {dt} s (plausibility=False skips this check)")
    now = tracks[:, -1]  # [N, 2]
    reach = spec.half_range_m + spec.cell_m
    bad = (np.abs(now[:, 1]) > reach) | (np.abs(now[:, 0]) > MAX_NBR_DX_M)
    if bad.any():
        n = int(np.argmax(bad))
        i, c = (int(v) for v in occupied[n])
        x, y = (float(v) for v in now[n])
        raise InputError(f"nbrs of target {i}, cell {c}: the neighbour is now at ({x:.1f}, {y:.1f}) m from the "
                         f"target; expected |y| <= {reach:.1f} m and |x| <= {MAX_NBR_DX_M:.0f} m; likely cause: "
                         "neighbours not in the target's frame, or feet instead of metres "
                         "(plausibility=False skips this check)")
    col = np.arange(spec.num_cells) // spec.grid_rows - spec.grid_cols // 2  # -1 left, 0 own, +1 right
    adjacent = col[occupied[:, 1]] != 0  # [N]
    if adjacent.sum() >= MIN_ADJACENT:
        med = float(np.median(np.abs(now[adjacent, 0])))
        if med > MAX_MEDIAN_ADJACENT_DX_M:
            raise InputError(f"nbrs: the {int(adjacent.sum())} neighbours in the adjacent lanes are a median "
                             f"{med:.1f} m aside; expected about one lane width (~3.7 m, at most "
                             f"{MAX_MEDIAN_ADJACENT_DX_M:.0f} m); likely cause: feet instead of metres "
                             "(plausibility=False skips this check)")


def check_tracks(vehicle_id: np.ndarray, t_s: np.ndarray, x_m: np.ndarray, y_m: np.ndarray,
                 lane: np.ndarray | None = None, origin_xy: np.ndarray | None = None,
                 forward_xy: np.ndarray | None = None, target_lane: np.ndarray | None = None) -> None:
    """Raw tracks (1-D arrays, validated): speed between a vehicle's rows and, given the
    targets' frames (origin_xy, forward_xy [A, 2]) and lanes (target_lane [A]), the lane width."""
    order = np.lexsort((t_s, vehicle_id))
    v, t, x, y = vehicle_id[order], t_s[order], x_m[order], y_m[order]
    same = (v[1:] == v[:-1]) & (t[1:] > t[:-1])
    if same.any():
        speed = np.hypot(np.diff(x), np.diff(y))[same] / np.diff(t)[same]
        if np.any(speed > MAX_SPEED_MPS):
            j = int(np.flatnonzero(same)[np.argmax(speed > MAX_SPEED_MPS)])
            raise InputError(f"vehicle {int(v[j])}: {float(speed[np.argmax(speed > MAX_SPEED_MPS)]):.1f} m/s between "
                             f"t = {float(t[j]):.2f} s and {float(t[j + 1]):.2f} s; expected at most "
                             f"{MAX_SPEED_MPS:.0f} m/s; likely cause: feet instead of metres, or t_s not in "
                             "seconds (plausibility=False skips this check)")
    now = np.abs(t_s - t_s.max()) < 1e-3
    if origin_xy is not None and forward_xy is not None and len(origin_xy):
        check_heading_motion(vehicle_id, t_s, x_m, y_m, origin_xy, forward_xy)
    if origin_xy is None or lane is None or target_lane is None or not origin_xy.size:
        return
    have = now & (lane >= 0)
    if have.sum() < 2:
        return
    o, f, la = origin_xy, forward_xy, target_lane
    # each target (origin o, lane la) against every row now: its lateral offset x' in the frame
    lx = (x_m[have][None, :] - o[:, :1]) * f[:, 1:] - (y_m[have][None, :] - o[:, 1:]) * f[:, :1]
    ly = (x_m[have][None, :] - o[:, :1]) * f[:, :1] + (y_m[have][None, :] - o[:, 1:]) * f[:, 1:]
    dl = lane[have][None, :] - la[:, None]
    # rows near the target only (along travel, and at most two lanes aside): far rows of other
    # roads number their lanes on their own (urban maps), and would make any width
    use = (la[:, None] >= 0) & (dl != 0) & (np.abs(dl) <= LANE_CHECK_MAX_LANES) & (np.abs(ly) <= LANE_CHECK_RANGE_M)
    if use.sum() < 2:
        return
    # the lower quartile: true neighbours cluster at the lane width; rows of another road whose
    # lanes are numbered on their own (urban maps) only add wider values
    width = float(np.percentile(np.abs(lx[use]) / np.abs(dl[use]), LANE_WIDTH_QUANTILE * 100))
    if width > MAX_LANE_WIDTH_M:
        raise InputError(f"tracks: the lateral offsets and the lane ids imply lanes {width:.1f} m wide; expected "
                         f"about 3.7 m (at most {MAX_LANE_WIDTH_M:.0f} m); likely cause: feet instead of metres "
                         "(plausibility=False skips this check)")


def check_heading_motion(vehicle_id: np.ndarray, t_s: np.ndarray, x_m: np.ndarray, y_m: np.ndarray,
                         origin_xy: np.ndarray, forward_xy: np.ndarray,
                         window_s: float = HEADING_CHECK_WINDOW_S) -> None:
    """Each target (the vehicle whose row at the latest time is at its frame's origin, within
    ORIGIN_TOL_M) against its motion from the row nearest ``window_s`` before: InputError
    naming the vehicle, its heading, its motion and what was expected when it moves faster
    than FLIP_MIN_SPEED_MPS more than FLIP_MAX_OFF_DEG away from its frame's direction of
    travel (forward_xy: the heading_rad given). Targets without a row at least half a
    window back, or without their own row now, are not judged."""
    t_s = np.asarray(t_s, np.float64)
    x_m, y_m = np.asarray(x_m, np.float64), np.asarray(y_m, np.float64)
    t_now = float(t_s.max())
    now = np.flatnonzero(np.abs(t_s - t_now) < 1e-3)
    o = np.asarray(origin_xy, np.float64)
    f = np.asarray(forward_xy, np.float64)
    d = np.hypot(o[:, None, 0] - x_m[now][None], o[:, None, 1] - y_m[now][None])  # [A, rows now]
    cos_max = np.cos(np.deg2rad(FLIP_MAX_OFF_DEG))
    # (1) each target's own row now: the nearest row now, if within ORIGIN_TOL_M of its origin
    j = np.argmin(d, axis=1)
    row = now[j]  # [A]
    judged = d[np.arange(o.shape[0]), j] <= ORIGIN_TOL_M
    # (2) each vehicle's row nearest window_s back among its rows at least half a window back
    # (ties: the first row), as one sort: by vehicle, then |t - (t_now - window_s)|, then row
    back = np.flatnonzero(t_s <= t_now - 0.5 * window_s)
    by = back[np.lexsort((back, np.abs(t_s[back] - (t_now - window_s)), vehicle_id[back]))]
    first = np.ones(by.size, bool)
    first[1:] = vehicle_id[by[1:]] != vehicle_id[by[:-1]]
    vids, k_of = vehicle_id[by[first]], by[first]  # vehicles ascending, their row back
    if vids.size:
        pos = np.minimum(np.searchsorted(vids, vehicle_id[row]), vids.size - 1)
        judged &= vids[pos] == vehicle_id[row]  # a vehicle without such a row is not judged
        k = k_of[pos]
    else:
        judged[:], k = False, row
    # (3) the motion between the two rows against the frame's direction of travel
    dx, dy = x_m[row] - x_m[k], y_m[row] - y_m[k]
    dist = np.hypot(dx, dy)
    with np.errstate(divide="ignore", invalid="ignore"):
        speed = dist / (t_now - t_s[k])
        off_axis = (dx * f[:, 0] + dy * f[:, 1]) / dist < cos_max
    flipped = judged & (speed > FLIP_MIN_SPEED_MPS) & off_axis
    if flipped.any():
        a = int(np.argmax(flipped))
        vid, k, dx, dy, speed = vehicle_id[row[a]], k[a], dx[a], dy[a], float(speed[a])
        heading = float(np.arctan2(f[a, 1], f[a, 0]))
        motion = float(np.arctan2(dy, dx))
        off = float(np.degrees(abs((heading - motion + np.pi) % (2 * np.pi) - np.pi)))
        raise InputError(f"vehicle {int(vid)}: heading {heading:.3f} rad ({np.degrees(heading):.1f} deg) at "
                         f"t = {t_now:.2f} s points {off:.0f} deg away from its motion over the last "
                         f"{t_now - float(t_s[k]):.1f} s ({motion:.3f} rad, {np.degrees(motion):.1f} deg, at "
                         f"{speed:.1f} m/s); expected a heading_rad within {FLIP_MAX_OFF_DEG:.0f} deg of the "
                         f"direction of travel for a vehicle moving faster than {FLIP_MIN_SPEED_MPS:g} m/s; likely "
                         "cause: a flipped tracker heading (off by pi), or degrees instead of radians "
                         "(plausibility=False skips this check)")
