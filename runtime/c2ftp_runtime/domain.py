"""Know the domain: per-target flags of what the model has not seen in training (numpy only).

A history [B, 16, 2] in the target frame (docs/FRAMES.md: origin at the target now, y along
its heading / motion, x to the right) says how the target moves now. These are the motion
estimates every user in the project reads (the motion classes of c2ftp.metrics.motion, the
CTRA grid baseline, the flags below), defined once here:

- the displacement over a window ``w`` = 1 s ending at step ``end``: p(end) - p(end - w);
- its direction: atan2(dy, dx) in the target frame (radians counter-clockwise from +x', so
  straight ahead is pi/2 and a left turn increases it); a displacement shorter than
  ``MIN_DIRECTION_M`` has no direction (NaN);
- speed now: the last second's displacement / 1 s;
- yaw rate now: the direction change from the second before (p(-1 s) - p(-2 s)) to the last
  second (p(0) - p(-1 s)), per second; 0 where either displacement has no direction
  (slower than 1 m/s: tracker noise turns a short displacement any way);
- acceleration now: the change of the two seconds' speeds, per second.

``domain_flags`` compares them with the training splits' ranges (constants below, measured
on data/{metric,commonroad,mona}/train.npz: the bundle 1.6's training data).
"""
from __future__ import annotations

import numpy as np

DT_S = 0.2
WINDOW_S = 1.0
MIN_DIRECTION_M = 1.0  # the frame rule's min_motion_m: shorter displacements have no direction

# Measured with ``training_ranges`` below on the three training splits of bundle 1.6 together
# (``training_ranges([np.load(f)["hist"] for f in data/{metric,commonroad,mona}/train.npz])``:
# 78317 windows; 76191 with a defined yaw rate): the 99.9th percentile of |yaw rate| and of
# the speed over the last second. Per split (p99.9 |yaw rate| / p99.9 speed): NGSIM US-101
# 0.228 rad/s / 21.6 m/s, CommonRoad 0.097 / 20.7, MONA 0.166 / 22.0. (Training also scales
# speeds by up to +-15 % (aug_speed_range), so the model saw up to ~1.15 x these speeds.)
TRAIN_YAW_RATE_P999_RAD_S = 0.2112
TRAIN_SPEED_P999_MPS = 21.67
# the largest values seen, for reference (not the bounds)
TRAIN_YAW_RATE_MAX_RAD_S = 0.5997
TRAIN_SPEED_MAX_MPS = 23.99

MOVING_MPS = 2.0  # a target at least this fast over the last second has a direction to judge
MAX_HEADING_OFF_RAD = np.pi / 2  # its motion more than this from the frame's +y: heading against motion
# ``sideways``: the last second's displacement at least SIDEWAYS_MIN_M long and more than
# SIDEWAYS_MIN_OFF_RAD from the frame's heading axis (+y or -y). A car moves along its heading,
# so this is a track's position jump or a wrong heading. On the training splits together no
# window moves so (0 of 78,317; at 0.3 m, 2; the most sideways one with a displacement of at
# least 1 m is 46 degrees off); NGSIM US-101 test has 22 (three standing cars whose track
# moves 0.5-2 m across the road in a second), CommonRoad and MONA test none.
SIDEWAYS_MIN_M = 0.5
SIDEWAYS_MIN_OFF_RAD = np.pi / 3


def window_steps(dt_s: float = DT_S, window_s: float = WINDOW_S) -> int:
    return max(1, int(round(window_s / dt_s)))


def displacement(traj: np.ndarray, end: int = -1, n: int = 5) -> np.ndarray:
    """traj [..., T, 2] -> [..., 2]: traj[end] - traj[end - n] (negative indices from the end)."""
    t = np.asarray(traj, np.float64)
    T = t.shape[-2]
    e = end % T
    return t[..., e, :] - t[..., e - n, :]


def direction(d: np.ndarray, min_m: float = MIN_DIRECTION_M) -> np.ndarray:
    """Direction (radians, atan2(dy, dx)) of displacements [..., 2]; NaN where shorter than min_m."""
    d = np.asarray(d, np.float64)
    ang = np.arctan2(d[..., 1], d[..., 0])
    return np.where(np.hypot(d[..., 0], d[..., 1]) >= min_m, ang, np.nan)


def wrap(a):
    """Angles to [-pi, pi)."""
    return (np.asarray(a, np.float64) + np.pi) % (2 * np.pi) - np.pi


def motion_now(hist: np.ndarray, dt_s: float = DT_S, window_s: float = WINDOW_S) -> dict:
    """hist [B, T, 2] (target frame) -> {"speed", "yaw_rate", "accel", "direction"} [B] float64:
    the module's definitions (speed m/s, yaw rate rad/s, acceleration m/s^2, the last
    second's direction, NaN when it moved less than MIN_DIRECTION_M)."""
    n = window_steps(dt_s, window_s)
    d1 = displacement(hist, -1, n)
    d0 = displacement(hist, -1 - n, n)
    w = n * dt_s
    a1, a0 = direction(d1), direction(d0)
    yaw = np.where(np.isfinite(a1) & np.isfinite(a0), wrap(a1 - a0), 0.0) / w
    v1, v0 = np.hypot(d1[..., 0], d1[..., 1]) / w, np.hypot(d0[..., 0], d0[..., 1]) / w
    return {"speed": v1, "yaw_rate": np.nan_to_num(yaw), "accel": (v1 - v0) / w, "direction": a1}


def domain_flags(hist: np.ndarray, dt_s: float = DT_S) -> dict:
    """hist [B, T, 2] in the target frame -> dict of [B] bool arrays, True where the target is
    outside what the training data showed:

    - ``yaw_rate``: |yaw rate now| above TRAIN_YAW_RATE_P999_RAD_S (turning harder than 99.9 %
      of the training windows);
    - ``speed``: the speed now above TRAIN_SPEED_P999_MPS;
    - ``heading_vs_motion``: moving (>= MOVING_MPS) with its last second's motion more than
      90 degrees from the frame's +y (the heading the frame was built from points against
      the motion: a flipped tracker heading, or reversing);
    - ``sideways``: ``moves_sideways`` (its last second's motion across its heading);
    - ``any``: one of them.
    """
    hist = np.asarray(hist, np.float64)
    if hist.ndim != 3 or hist.shape[-1] != 2 or hist.shape[1] < 2 * window_steps(dt_s) + 1:
        raise ValueError(f"hist has shape {hist.shape}; expected [B, T >= {2 * window_steps(dt_s) + 1}, 2]")
    m = motion_now(hist, dt_s)
    d1 = displacement(hist, -1, window_steps(dt_s))
    off = np.abs(wrap(np.arctan2(d1[:, 1], d1[:, 0]) - np.pi / 2))
    flags = {"yaw_rate": np.abs(m["yaw_rate"]) > TRAIN_YAW_RATE_P999_RAD_S,
             "speed": m["speed"] > TRAIN_SPEED_P999_MPS,
             "heading_vs_motion": (m["speed"] >= MOVING_MPS) & (off > MAX_HEADING_OFF_RAD),
             "sideways": moves_sideways(hist, dt_s)}
    flags["any"] = flags["yaw_rate"] | flags["speed"] | flags["heading_vs_motion"] | flags["sideways"]
    return flags


def moves_sideways(hist: np.ndarray, dt_s: float = DT_S) -> np.ndarray:
    """hist [B, T, 2] (target frame) -> [B] bool: the last second's displacement is at least
    SIDEWAYS_MIN_M long and its direction more than SIDEWAYS_MIN_OFF_RAD from the frame's heading
    axis (|dx| > tan(SIDEWAYS_MIN_OFF_RAD) |dy|, forwards or backwards)."""
    d = displacement(np.asarray(hist, np.float64), -1, window_steps(dt_s))
    return (np.hypot(d[:, 0], d[:, 1]) >= SIDEWAYS_MIN_M) & \
        (np.abs(d[:, 0]) > np.tan(SIDEWAYS_MIN_OFF_RAD) * np.abs(d[:, 1]))


def training_ranges(hists, dt_s: float = DT_S, q: float = 99.9) -> dict:
    """The numbers behind the constants: hists (iterable of [N, T, 2]) -> percentile q and
    maximum of |yaw rate| (windows with a defined yaw rate) and of the speed."""
    yaw, speed = [], []
    n = window_steps(dt_s)
    for h in hists:
        m = motion_now(h, dt_s)
        defined = (np.hypot(*displacement(h, -1, n).T) >= MIN_DIRECTION_M) & \
                  (np.hypot(*displacement(h, -1 - n, n).T) >= MIN_DIRECTION_M)
        yaw.append(np.abs(m["yaw_rate"][defined]))
        speed.append(m["speed"])
    yaw, speed = np.concatenate(yaw), np.concatenate(speed)
    return {"windows": int(speed.size), "yaw_defined": int(yaw.size),
            f"yaw_rate_p{q:g}_rad_s": float(np.percentile(yaw, q)), "yaw_rate_max_rad_s": float(yaw.max()),
            f"speed_p{q:g}_mps": float(np.percentile(speed, q)), "speed_max_mps": float(speed.max())}


__all__ = ["domain_flags", "moves_sideways", "motion_now", "training_ranges", "displacement", "direction", "wrap"]
