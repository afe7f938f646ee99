"""The coarse decoder's kinematic base in torch (inside the exported graph): the twin of
c2ftp_runtime.kinematics.ctra_base, rules (1)-(4) there; tests/test_kinematic_base.py holds the
two to one another and to known circles."""
from __future__ import annotations

import math

import torch

from c2ftp_runtime.domain import MIN_DIRECTION_M, window_steps
from c2ftp_runtime.kinematics import BASE_ACCEL_RANGE_MPS2, BASE_MAX_YAW_RATE_RAD_S


def _sinc(x):
    """sin(x) / x, 1 at 0 (no division by zero in the graph or its gradient)."""
    small = x.abs() < 1e-4
    safe = torch.where(small, torch.ones_like(x), x)
    return torch.where(small, 1.0 - x * x / 6.0, torch.sin(safe) / safe)


def _direction(d):
    """atan2 of [B, 2] chords; a zero chord reads as the frame's +y (ONNX writes atan2 as atan(y / x)
    with corrections, which is nan at 0 / 0 where torch gives 0; every use multiplies it by a
    zero length or masks it, so the value is immaterial, only finite)."""
    zero = (d[:, 0] == 0) & (d[:, 1] == 0)
    y = torch.where(zero, torch.ones_like(d[:, 1]), d[:, 1])
    return torch.atan2(y, d[:, 0])


def ctra_base(hist, num_fut_steps: int, dt_s: float, accel: bool = True, yaw_deadzone_rad_s: float = 0.0):
    """[B, T_h, 2] -> [B, T_f, 2] (target frame, metres); ``accel=False``: a = 0 ("ctrv");
    ``yaw_deadzone_rad_s``: rule (3b)."""
    n = window_steps(dt_s)
    w = n * dt_s
    d1 = hist[:, -1] - hist[:, -1 - n]  # (2): domain.motion_now
    d0 = hist[:, -1 - n] - hist[:, -1 - 2 * n]
    l1, l0 = torch.linalg.vector_norm(d1, dim=-1), torch.linalg.vector_norm(d0, dim=-1)
    turn = _direction(d1) - _direction(d0)
    turn = torch.remainder(turn + math.pi, 2 * math.pi) - math.pi
    ok = (l1 >= MIN_DIRECTION_M) & (l0 >= MIN_DIRECTION_M)
    om = torch.where(ok, turn, torch.zeros_like(turn)) / w
    om = om.clamp(-BASE_MAX_YAW_RATE_RAD_S, BASE_MAX_YAW_RATE_RAD_S)  # (3)
    if yaw_deadzone_rad_s > 0:  # (3b)
        om = torch.sign(om) * torch.clamp(om.abs() - yaw_deadzone_rad_s, min=0.0)
    acc = ((l1 - l0) / w / w).clamp(*BASE_ACCEL_RANGE_MPS2) if accel else torch.zeros_like(om)
    d = hist[:, -1] - hist[:, -2]  # (1): the last chord, advanced half a step
    speed = torch.linalg.vector_norm(d, dim=-1) / dt_s / _sinc(om * dt_s / 2)
    heading = _direction(d) + om * dt_s / 2
    # (4) kinematics.ctra_rollout: the distance at each knot (a braking car stops), each step a
    # chord at its mid heading
    t = dt_s * torch.arange(num_fut_steps + 1, dtype=hist.dtype, device=hist.device)[None]  # [1, T + 1]
    v0, a = speed[:, None], acc[:, None]
    t_stop = torch.where(a < 0, v0 / torch.where(a < 0, -a, torch.ones_like(a)), torch.full_like(a, float("inf")))
    te = torch.minimum(t, t_stop)
    dist = v0 * te + 0.5 * a * te * te
    step = dist[:, 1:] - dist[:, :-1]
    chord = step * _sinc(om[:, None] * dt_s / 2)
    mid = heading[:, None] + om[:, None] * (t[:, :-1] + 0.5 * dt_s)
    out = torch.stack([torch.cumsum(chord * torch.cos(mid), -1), torch.cumsum(chord * torch.sin(mid), -1)], -1)
    return hist[:, -1:, :] + out
