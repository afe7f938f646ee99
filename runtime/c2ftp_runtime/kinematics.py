"""Constant turn rate and acceleration (CTRA) rollouts from a target-frame history, torch-free:
the rule behind the CTRA grid baseline (c2ftp.metrics.kinematic_grid) and the kinematic
samples the Predictor mixes in where a history turns (turns.py).
"""
from __future__ import annotations

import numpy as np

from .domain import MIN_DIRECTION_M, motion_now, window_steps


def ctra_rollout(speed, heading, accel, omega, num_fut_steps: int, dt_s: float) -> np.ndarray:
    """Constant turn rate and acceleration from the present state: speed [N] (m/s), heading [N]
    (radians, atan2 convention of the target frame: pi/2 straight ahead), accel / omega [N, K]
    -> positions [N, K, T, 2] relative to the position now.

    Per step: the arc length travelled (the speed max(v + a t, 0): a braking car stops, it
    does not reverse) along a chord at the step's mid heading, L * sinc(omega dt / 2): exact
    on a circle (a = 0) and on a straight line (omega = 0) for any dt."""
    v0 = np.asarray(speed, np.float64)[:, None, None]
    th0 = np.asarray(heading, np.float64)[:, None, None]
    a = np.asarray(accel, np.float64)[..., None]
    w = np.asarray(omega, np.float64)[..., None]
    t = dt_s * np.arange(num_fut_steps + 1)  # knots 0 .. T
    with np.errstate(divide="ignore"):
        t_stop = np.where(a < 0, v0 / np.where(a < 0, -a, 1.0), np.inf)
    te = np.minimum(t, t_stop)
    dist = v0 * te + 0.5 * a * te * te  # [N, K, T + 1]
    step = np.diff(dist, axis=-1)
    chord = step * np.sinc(w * dt_s / (2 * np.pi))  # np.sinc(x) = sin(pi x) / (pi x)
    mid = th0 + w * (t[:-1] + 0.5 * dt_s)
    out = np.stack([np.cumsum(chord * np.cos(mid), -1), np.cumsum(chord * np.sin(mid), -1)], axis=-1)
    return out


def ctra_state(hist: np.ndarray, dt_s: float, accel, omega, heading: str = "motion") -> tuple[np.ndarray, np.ndarray]:
    """The present (speed [N, K], heading [N, K]) of each (accel, omega) [N, K] sample.

    The last second's chord p(0) - p(-1 s) is the motion at its midpoint (-0.5 s): its
    direction is the heading then and chord / sinc(omega w / 2) / w the speed then (the arc
    length of a turn at omega); both are advanced half a window by the sample's omega and
    accel. With omega = 0, a = 0 the rollout is the last second's velocity kept (the CV of
    ``kinematic_grid``). The direction of a chord shorter than MIN_DIRECTION_M (1 m) is
    the frame's +y (the heading the frame was built from). ``heading="frame"``: every
    rollout starts along the frame's +y (the heading now, no half-window advance)."""
    n = window_steps(dt_s)
    w = n * dt_s
    d = np.asarray(hist[:, -1] - hist[:, -1 - n], np.float64)  # [N, 2]
    length = np.hypot(d[:, 0], d[:, 1])
    th = np.where(length >= MIN_DIRECTION_M, np.arctan2(d[:, 1], d[:, 0]), np.pi / 2)[:, None]
    v_mid = length[:, None] / w / np.sinc(omega * w / (2 * np.pi))
    speed = np.maximum(v_mid + accel * w / 2, 0.0)
    if heading == "frame":
        return speed, np.full(np.shape(omega), np.pi / 2)
    if heading != "motion":
        raise ValueError(f"heading={heading!r}; expected 'motion' or 'frame'")
    return speed, th + omega * w / 2


# the kinematic base's turn rate and acceleration are kept within what drivers do (rule (3))
BASE_MAX_YAW_RATE_RAD_S = 0.6
BASE_ACCEL_RANGE_MPS2 = (-4.0, 2.0)


def yaw_deadzone(omega, deadzone_rad_s: float):
    """Rule (3b) of ``ctra_base``: sign(omega) * max(|omega| - deadzone, 0), continuous in omega."""
    return np.sign(omega) * np.maximum(np.abs(omega) - deadzone_rad_s, 0.0)


def ctra_base(hist: np.ndarray, num_fut_steps: int, dt_s: float, accel: bool = True,
              yaw_deadzone_rad_s: float = 0.0) -> np.ndarray:
    """hist [B, T_h, 2] (target frame) -> [B, T_f, 2]: the CTRA rollout the coarse decoder's
    means are residuals on (ModelConfig.kinematic_base = "ctra"; the torch twin computes it
    inside the graph, c2ftp.modules.kinematic_base).

    (1) Speed and heading from the last history displacement (what constant velocity repeats),
        the chord of an arc at the yaw rate of (2): its direction advanced half a step to now,
        its length / sinc(omega dt / 2) the arc's speed (both unchanged at omega = 0).
    (2) Yaw rate and acceleration from domain.motion_now (the last second's chord against the
        one before it; no yaw rate where either chord is shorter than MIN_DIRECTION_M).
    (3) Both clipped to |yaw rate| <= BASE_MAX_YAW_RATE_RAD_S, acceleration within
        BASE_ACCEL_RANGE_MPS2.
    (3b) Then the yaw rate shrunk by ``yaw_deadzone_rad_s`` toward 0 (``yaw_deadzone``): a
        history's heading noise (a yaw rate of a few hundredths, extrapolated over 5 s, moves
        the endpoint metres sideways) leaves the base straight, and the base stays continuous
        where a real turn begins.
    (4) ``ctra_rollout`` from that state: with a = omega = 0 exactly constant velocity.
    ``accel=False``: the acceleration taken as 0 (constant turn rate and velocity, "ctrv").
    """
    h = np.asarray(hist, np.float64)
    m = motion_now(h, dt_s)
    om = yaw_deadzone(np.clip(m["yaw_rate"], -BASE_MAX_YAW_RATE_RAD_S, BASE_MAX_YAW_RATE_RAD_S), yaw_deadzone_rad_s)
    acc = np.clip(m["accel"], *BASE_ACCEL_RANGE_MPS2) if accel else np.zeros_like(om)
    d = h[:, -1] - h[:, -2]
    speed = np.hypot(d[:, 0], d[:, 1]) / dt_s / np.sinc(om * dt_s / (2 * np.pi))
    heading = np.arctan2(d[:, 1], d[:, 0]) + om * dt_s / 2
    return h[:, -1:, :] + ctra_rollout(speed, heading, acc[:, None], om[:, None], num_fut_steps, dt_s)[:, 0]
