"""Motion classes of a window (history + truth future, target frame): the one definition.

Directions are those of c2ftp_runtime.domain (atan2 of a displacement in the target frame;
a displacement shorter than MIN_DIRECTION_M = 1 m has none):

- the direction at the end of the history: the last second's displacement
  hist[-1] - hist[-6]; shorter than 1 m: the whole history's hist[-1] - hist[0]; shorter
  too: the frame's +y (pi/2, the heading the target frame was built from);
- the direction at the end of the future: the future's last second fut[-1] - fut[-6];
  shorter than 1 m (it slows to a stop): the whole future's displacement fut[-1] - (0, 0);
  shorter too: none.

Classes, in this order:

- ``standing``: the speed over the last second of history below STANDING_SPEED_MPS (0.5 m/s)
  AND the future never more than STANDING_FUTURE_M (1 m) from the position now (a car at
  rest, tracker jitter included, that stays at rest);
- ``turning``: not standing, and the end-of-history and end-of-future directions differ by
  at least TURN_RAD (0.3 rad, 17 degrees), wrapped to [-pi, pi): intersections, roundabouts,
  U-turns (a lane change turns back to the road's direction by the end and stays below it);
- ``straight``: the rest (moving along the road, starting, stopping, changing lanes).
"""
from __future__ import annotations

import numpy as np

from c2ftp_runtime.domain import direction, displacement, window_steps, wrap

from .kinematic_grid import miss_rate
from .trajectory import min_ade_fde

TURN_RAD = 0.3
STANDING_SPEED_MPS = 0.5
STANDING_FUTURE_M = 1.0
CLASSES = ("straight", "turning", "standing")
STRAIGHT, TURNING, STANDING = 0, 1, 2
DEFINITION = {
    "turning": f"direction of motion over the last second of history vs over the last second of the future "
               f"differ by >= {TURN_RAD} rad (not standing)",
    "standing": f"speed over the last second of history < {STANDING_SPEED_MPS} m/s and the future within "
                f"{STANDING_FUTURE_M} m of the position now",
    "straight": "the rest",
    "module": "c2ftp/metrics/motion.py"}


def _first_direction(*displacements) -> np.ndarray:
    """The direction of the first displacement (each [N, 2]) at least 1 m long; NaN if none."""
    out = np.full(displacements[0].shape[0], np.nan)
    for d in displacements:
        a = direction(d)
        out = np.where(np.isnan(out), a, out)
    return out


def end_directions(hist, fut, dt_s: float = 0.2) -> tuple[np.ndarray, np.ndarray]:
    """(end-of-history direction [N] (always defined), end-of-future direction [N] (NaN: none))."""
    hist, fut = np.asarray(hist, np.float64), np.asarray(fut, np.float64)
    n = window_steps(dt_s)
    h = _first_direction(displacement(hist, -1, n), hist[:, -1] - hist[:, 0])
    h = np.where(np.isnan(h), np.pi / 2, h)
    f = _first_direction(displacement(fut, -1, n), fut[:, -1] - hist[:, -1])
    return h, f


def heading_change(hist, fut, dt_s: float = 0.2) -> np.ndarray:
    """[N] the end-of-future direction minus the end-of-history direction (radians, [-pi, pi);
    positive: a left turn; NaN where the future has no direction)."""
    h, f = end_directions(hist, fut, dt_s)
    return wrap(f - h)


def motion_classes(hist, fut, dt_s: float = 0.2) -> np.ndarray:
    """hist [N, T_h, 2], fut [N, T_f, 2] (target frame, metres) -> [N] int: STRAIGHT, TURNING or STANDING."""
    hist, fut = np.asarray(hist, np.float64), np.asarray(fut, np.float64)
    n = window_steps(dt_s)
    speed = np.linalg.norm(displacement(hist, -1, n), axis=-1) / (n * dt_s)
    reach = np.linalg.norm(fut - hist[:, -1:, :], axis=-1).max(axis=1)
    standing = (speed < STANDING_SPEED_MPS) & (reach < STANDING_FUTURE_M)
    turn = np.abs(np.nan_to_num(heading_change(hist, fut, dt_s))) >= TURN_RAD
    out = np.full(hist.shape[0], STRAIGHT, np.int64)
    out[turn] = TURNING
    out[standing] = STANDING
    return out


def class_counts(classes) -> dict:
    c = np.asarray(classes)
    return {name: int(np.sum(c == i)) for i, name in enumerate(CLASSES)}


def group_metrics(samples, fut, groups: dict) -> dict:
    """samples [N, K, T, 2] (or [N, T, 2], one sample) and boolean masks {name: [N]} ->
    {name: {"n", "minADE", "minFDE" [5], "miss_rate_2m"}} (None for an empty group)."""
    s = np.asarray(samples)
    if s.ndim == 3:
        s = s[:, None]
    out = {}
    for name, sel in groups.items():
        sel = np.asarray(sel, bool)
        if not sel.any():
            out[name] = None
            continue
        ade, fde = min_ade_fde(s[sel], fut[sel])
        out[name] = {"n": int(sel.sum()), "minADE": ade, "minFDE": fde, "miss_rate_2m": miss_rate(s[sel], fut[sel])}
    return out


def class_metrics(samples, fut, classes) -> dict:
    """``group_metrics`` over the motion classes [N] (CLASSES order)."""
    c = np.asarray(classes)
    return group_metrics(samples, fut, {name: c == i for i, name in enumerate(CLASSES)})


def mean_group_metrics(runs: list) -> dict:
    """The mean over runs (sampling seeds) of ``group_metrics`` dicts, group by group (None
    stays None); with several runs each one's minFDE at 5 s and miss rate beside."""
    out = {}
    for g, first in runs[0].items():
        if first is None:
            out[g] = None
            continue
        out[g] = {"n": first["n"],
                  **{m: np.mean([r[g][m] for r in runs], axis=0).tolist() for m in ("minADE", "minFDE")},
                  "miss_rate_2m": float(np.mean([r[g]["miss_rate_2m"] for r in runs]))}
        if len(runs) > 1:
            out[g]["minFDE_5s_per_run"] = [r[g]["minFDE"][-1] for r in runs]
            out[g]["miss_rate_2m_per_run"] = [r[g]["miss_rate_2m"] for r in runs]
    return out
