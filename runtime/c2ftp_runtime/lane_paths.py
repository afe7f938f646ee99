"""Samples along the caller's lane paths: where a target's lanes curve ahead, some of its K
samples follow them. The turns the model misses begin after the prediction time, where no
history shows them; a car's map does (docs/RESULTS.md, "Turning").

The rule (``mix_lane_paths``, applied by the Predictor after the kinematic samples of turns.py):

1. Input per target: candidate paths, polylines [P >= 2, 2] in metres of the lane centre lines it
   can drive along from where it is (e.g. a map's lanelet and every successor branch, ~80 m),
   in the caller's frame for ``predict_tracks`` (moved into the target frame, frames.to_frame)
   or already in the target frame for ``predict``.
2. It fires for a target with a path that turns by at least ``min_turn_rad`` (the heading
   change from its first chord of STEP_M to its last, wrapped, absolute: ``turn_rad``): lanes
   that do not curve leave the samples alone. A moving target (speed now >= domain.MOVING_MPS)
   follows its paths at ``accels_mps2``; a slower one (a car waiting at a stop line) pulls away
   along them at ``pull_away_mps2`` (none: it is left alone).
3. Rollouts: each path in the order given, at each of the target's accelerations (rule 2) in
   turn, from the path's point nearest the target, at arc lengths v t + a t^2 / 2 (v its speed
   now; never backwards: a braking rollout stops where the speed reaches 0) for t = dt .. T_f dt,
   clamped to the path's end.
4. The first ``m = round(K * share)`` rollouts (fewer when there are fewer) replace the target's
   last m samples; rollouts in those places by turns.py are dropped from its kinematic count.
5. ``Prediction.lane_path_samples`` [B] says how many of each target's samples came from this rule.

The defaults were chosen on MONA's validation windows (lab/turning/map_paths_pilot.py: 8 of 20
samples, accelerations 0 / -1 / -2 / -3 m/s^2, 0.3 rad): MONA test's turning windows 7.87 ->
5.55 m minFDE at 5 s, the straight ones level. The pull-away accelerations are the quartiles and
the 90th percentile (0.47 / 0.95 / 1.36 / 1.67, rounded: 0.5 / 1.0 / 1.4 / 1.7 m/s^2) of the
constant accelerations that reach the 5 s arc length of MONA's training windows that start below
MOVING_MPS and drive off (565 windows; validation holds no slow turning window,
lab/turning/pull_away.py).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .domain import MOVING_MPS, motion_now
from .errors import InputError
from .frames import to_frame

STEP_M = 1.0  # rule 2: the least chord a path's heading at either end is read from


@dataclass(frozen=True)
class LanePathMix:
    share: float = 0.4  # rule 4: of K
    min_turn_rad: float = 0.3  # rule 2
    accels_mps2: tuple = (0.0, -1.0, -2.0, -3.0)  # rule 2: moving targets
    pull_away_mps2: tuple = (0.5, 1.0, 1.4, 1.7)  # rule 2: targets below MOVING_MPS (empty: none)

    def __post_init__(self):
        if not 0.0 < self.share <= 1.0:
            raise InputError(f"lane paths: share {self.share!r}; expected a share of K in (0, 1]")
        if not (np.isfinite(self.min_turn_rad) and self.min_turn_rad >= 0):
            raise InputError(f"lane paths: min_turn_rad {self.min_turn_rad!r}; expected radians >= 0")
        if not self.accels_mps2 or not all(np.isfinite(a) and a <= 0 for a in self.accels_mps2):
            raise InputError(f"lane paths: accels_mps2 {list(self.accels_mps2)}; expected at least one "
                             "acceleration <= 0 m/s^2 (a path is followed at the speed now or braking)")
        if not all(np.isfinite(a) and a > 0 for a in self.pull_away_mps2):
            raise InputError(f"lane paths: pull_away_mps2 {list(self.pull_away_mps2)}; expected accelerations "
                             "> 0 m/s^2 (a slow target pulls away), or none")


def _as_points(path):
    """A polyline as float64, or None where it is no array of numbers (a string, ragged rows)."""
    if isinstance(path, str):
        return None
    try:
        return np.asarray(path, dtype=np.float64)
    except (TypeError, ValueError):
        return None


def check_path(path, what: str) -> np.ndarray:
    """One polyline -> float64 [P, 2], or InputError naming ``what`` and the expectation."""
    p = _as_points(path)
    if p is None or p.ndim != 2 or p.shape[1] != 2 or p.shape[0] < 2:
        shape = None if p is None else list(p.shape)
        raise InputError(f"{what}: a path of shape {shape}; expected a polyline [P >= 2, 2] of x, y metres")
    if not np.all(np.isfinite(p)):
        raise InputError(f"{what}: a path with non-finite points; expected finite x, y metres")
    if not np.any(p[1:] != p[:-1]):
        raise InputError(f"{what}: a path whose points all coincide; expected a polyline of some length")
    return p


def _arc(path: np.ndarray):
    """A polyline's non-empty segments: (starts [S, 2], unit directions [S, 2], lengths [S],
    cumulative arc length [S + 1])."""
    seg = np.diff(path, axis=0)
    length = np.hypot(seg[:, 0], seg[:, 1])
    keep = length > 0
    starts, seg, length = path[:-1][keep], seg[keep], length[keep]
    return starts, seg / length[:, None], length, np.concatenate([[0.0], np.cumsum(length)])


def _points_at(arc, s: np.ndarray) -> np.ndarray:
    """Points [N, 2] at arc lengths s [N] (clamped to the polyline)."""
    starts, dirs, length, cum = arc
    s = np.clip(s, 0.0, cum[-1])
    k = np.clip(np.searchsorted(cum, s, side="right") - 1, 0, length.size - 1)
    return starts[k] + (s - cum[k])[:, None] * dirs[k]


def _offsets(paths: list) -> np.ndarray:
    """[n + 1] start rows of n polylines stacked."""
    return np.concatenate([[0], np.cumsum([len(p) for p in paths])]).astype(np.int64)


def _entry(ps, what: str) -> list:
    """One target's entry (a list of polylines) -> its float64 arrays, unchecked beyond the type."""
    if isinstance(ps, (str, dict, np.ndarray)) or not hasattr(ps, "__len__"):
        raise InputError(f"{what}: {type(ps).__name__}; expected a list of polylines [P, 2]")
    return [_as_points(p) for p in ps]


def check_entries(entries: list) -> list[list[np.ndarray]]:
    """[(what, one target's entry)] -> each entry's checked float64 [P, 2] arrays: check_path's
    rule for every polyline, tested on all of them stacked at once; when that fails, check_path
    names the first bad one (its target's ``what`` and index)."""
    arrs = [_entry(ps, what) for what, ps in entries]
    flat = [a for ps in arrs for a in ps]
    if not flat:
        return arrs
    if all(isinstance(a, np.ndarray) and a.ndim == 2 and a.shape[1] == 2 and a.shape[0] >= 2 for a in flat):
        pts = np.concatenate(flat)
        off = _offsets(flat)
        moved = np.any(pts[1:] != pts[:-1], axis=1)  # segment j joins rows j and j + 1
        moved[off[1:-1] - 1] = False  # not the joins between polylines
        if np.all(np.isfinite(pts)) and np.all(np.add.reduceat(moved, off[:-1]) > 0):
            return arrs
    for what, ps in entries:
        for j, p in enumerate(ps):
            check_path(p, f"{what}[{j}]")  # raises for the first bad one
    raise AssertionError("the stacked check failed where no single path does")  # pragma: no cover


def check_paths(ps, what: str) -> list[np.ndarray]:
    """One target's entry (a list of polylines) -> checked float64 [P, 2] arrays."""
    return check_entries([(what, ps)])[0]


def paths_per_target(lane_paths, b: int):
    """Predictor.predict's ``lane_paths`` (None, or one entry per target: None or a list of
    target-frame polylines) -> None or [b] entries, checked (rule 1)."""
    if lane_paths is None:
        return None
    sized = hasattr(lane_paths, "__len__") and not isinstance(lane_paths, (str, dict, np.ndarray))
    if not sized or len(lane_paths) != b:
        got = f"{len(lane_paths)} entries" if sized else type(lane_paths).__name__
        raise InputError(f"lane_paths: {got}; expected None or one entry per target ({b}): None or a list of "
                         "polylines [P, 2] (target frame, metres)")
    given = [i for i, ps in enumerate(lane_paths) if ps is not None]
    out: list = [None] * b
    for i, ps in zip(given, check_entries([(f"lane_paths[{i}]", lane_paths[i]) for i in given])):
        out[i] = ps
    return out


def paths_in_frames(lane_paths, ids: np.ndarray, origin_xy: np.ndarray, forward_xy: np.ndarray):
    """predict_tracks' {vehicle id: [caller-frame polylines]} -> predict's per-target entries in
    each target's frame (rule 1, frames.to_frame); targets without paths get None, ids that
    are not targets are ignored."""
    if lane_paths is None:
        return None
    if not isinstance(lane_paths, dict):
        raise InputError(f"lane_paths: {type(lane_paths).__name__}; expected a dict {{vehicle id: [polylines "
                         "[P, 2] in the tracks' frame]}")
    out: list = [None] * ids.size
    given = [(i, v) for i, v in enumerate(ids.tolist()) if lane_paths.get(v) is not None]
    have = list(zip([i for i, _ in given], check_entries([(f"lane_paths[{v}]", lane_paths[v]) for _, v in given])))
    flat = [p for _, ps in have for p in ps]
    if not flat:
        for i, ps in have:
            out[i] = []
        return out
    pts = np.concatenate(flat)  # every path at once, each point with its own target's frame
    whose = np.repeat(np.array([i for i, ps in have for _ in ps]), [len(p) for p in flat])
    o, f = origin_xy[whose], forward_xy[whose]
    moved = np.stack(to_frame(o[:, 0], o[:, 1], f[:, 0], f[:, 1], pts[:, 0], pts[:, 1]), -1)
    pieces = np.split(moved, _offsets(flat)[1:-1])
    k = 0
    for i, ps in have:
        out[i] = pieces[k:k + len(ps)]
        k += len(ps)
    return out


def turn_rads(paths: list) -> np.ndarray:
    """Rule 2 for every polyline at once -> [len(paths)] radians: |heading at the end - heading
    at the start|, wrapped to [-pi, pi) (a U-turn reads pi); the start's heading from its first
    point to the first point at least STEP_M away, the end's from the last point at least STEP_M
    before the end to the end (however densely the path is drawn); 0 for a path shorter than that."""
    if not paths:
        return np.zeros(0)
    off = _offsets(paths)
    pts = np.concatenate(paths)
    lens = np.diff(off)
    first, last = np.repeat(pts[off[:-1]], lens, axis=0), np.repeat(pts[off[1:] - 1], lens, axis=0)
    row = np.arange(pts.shape[0])
    far0 = np.hypot(pts[:, 0] - first[:, 0], pts[:, 1] - first[:, 1]) >= STEP_M
    far1 = np.hypot(pts[:, 0] - last[:, 0], pts[:, 1] - last[:, 1]) >= STEP_M
    i0 = np.minimum.reduceat(np.where(far0, row, pts.shape[0]), off[:-1])  # first far from the start
    i1 = np.maximum.reduceat(np.where(far1, row, -1), off[:-1])  # last far from the end
    ok = (i0 < off[1:]) & (i1 >= off[:-1])
    i0, i1 = np.where(ok, i0, off[:-1]), np.where(ok, i1, off[:-1])
    u, w = pts[i0] - pts[off[:-1]], pts[off[1:] - 1] - pts[i1]
    a = np.arctan2(w[:, 1], w[:, 0]) - np.arctan2(u[:, 1], u[:, 0])
    return np.where(ok, np.abs((a + np.pi) % (2 * np.pi) - np.pi), 0.0)


def turn_rad(path: np.ndarray) -> float:
    """``turn_rads`` of one polyline."""
    return float(turn_rads([path])[0])


def rollout(path: np.ndarray, speed_mps: float, accel_mps2: float, num_steps: int, dt_s: float) -> np.ndarray:
    """Rule 3 for one path and acceleration: [num_steps, 2] points along ``path`` (the target at
    the origin of the path's frame)."""
    arc = _arc(path)
    starts, dirs, length, cum = arc
    # the nearest point to the origin: its segment and the arc length there
    along = np.clip(-(starts * dirs).sum(1), 0.0, length)
    near = starts + along[:, None] * dirs
    j = int(np.argmin(np.hypot(near[:, 0], near[:, 1])))
    t = np.arange(1, num_steps + 1) * dt_s
    if accel_mps2 < 0:
        t = np.minimum(t, speed_mps / -accel_mps2)
    return _points_at(arc, cum[j] + along[j] + speed_mps * t + 0.5 * accel_mps2 * t ** 2)


def mix_lane_paths(traj: np.ndarray, hist: np.ndarray, paths, mix: LanePathMix, dt_s: float,
                   kinematic: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """traj [B, K, T, 2] and hist [B, T_h, 2] (target frame), paths: [B] lists of float64 [P, 2]
    target-frame polylines (checked) or None -> (trajectories, lane-path counts [B] int64,
    kinematic counts [B]) by rules 2-5. ``traj`` is not modified."""
    b, k, t_f, _ = traj.shape
    counts = np.zeros(b, np.int64)
    kin = np.zeros(b, np.int64) if kinematic is None else kinematic.copy()
    m = min(k, max(1, int(round(k * mix.share))))
    speed = motion_now(hist, dt_s)["speed"]
    out = traj
    accels = [mix.accels_mps2 if v >= MOVING_MPS else mix.pull_away_mps2 for v in speed]  # rule 2
    given = [i for i in range(b) if paths[i] and accels[i]]
    if not given:
        return out, counts, kin
    turn = turn_rads([p for i in given for p in paths[i]])
    most = np.maximum.reduceat(turn, _offsets([paths[i] for i in given])[:-1])  # each target's sharpest path
    for i in np.asarray(given)[most >= mix.min_turn_rad].tolist():
        pairs = [(p, a) for p in paths[i] for a in accels[i]][:m]  # only the rollouts that are kept
        rolls = [rollout(p, float(speed[i]), a, t_f, dt_s) for p, a in pairs]
        if out is traj:
            out = traj.copy()
        n = len(rolls)
        out[i, k - n:] = np.asarray(rolls, dtype=traj.dtype)
        counts[i] = n
        kin[i] = max(0, int(kin[i]) - n)  # rule 4: the kinematic samples sit in the last places too
    return out, counts, kin


__all__ = ["LanePathMix", "mix_lane_paths", "paths_per_target", "paths_in_frames", "rollout", "turn_rad",
           "turn_rads", "check_path"]
