"""The K-sample kinematic grid: the bar any min-of-K model must clear (docs/DESIGN.md §5).

K constant-velocity futures over a grid of longitudinal accelerations x lateral offsets,
from the velocity over the last second; the lateral velocity is kept for ``lat_keep_s`` and
each lateral offset is reached with a smoothstep over ``lat_ramp_s``. Target frame, metres.

Beside it the CTRA grid (constant turn rate and acceleration, ``ctra_grid``): K rollouts of
(acceleration a, turn rate omega) pairs from the history's present state, for the turns the
lateral-offset grid cannot follow. Both are tuned on a validation split by one mechanism
(``choose_grid``: the candidate with the lowest minADE + minFDE at 5 s).
"""
from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from c2ftp_runtime.domain import motion_now
from c2ftp_runtime.kinematics import ctra_rollout, ctra_state

from .trajectory import min_ade_fde


@dataclass(frozen=True)
class GridSpec:
    accel_min: float = -1.5  # m/s^2
    accel_max: float = 1.0
    num_accels: int = 10
    lat_offset_m: float = 0.5  # two offsets, +- this
    lat_ramp_s: float = 4.0
    lat_keep_s: float = 0.5

    @property
    def k(self) -> int:
        return 2 * self.num_accels

    def to_dict(self) -> dict:
        return dict(asdict(self), k=self.k)


# candidates searched on a validation split (values around the previous session's choice)
CANDIDATES = [GridSpec(accel_min=a0, accel_max=a1, lat_offset_m=lat)
              for a0, a1 in ((-1.0, 0.5), (-1.5, 1.0), (-2.5, 1.5), (-3.5, 2.0))
              for lat in (0.25, 0.5, 1.0)]


def kinematic_grid(hist: np.ndarray, num_fut_steps: int, dt_s: float, g: GridSpec = GridSpec()) -> np.ndarray:
    """hist [N, T_h, 2] -> [N, K, T_f, 2] with K = 2 * num_accels."""
    n_last = int(round(1.0 / dt_s))
    v = (hist[:, -1] - hist[:, -1 - n_last]).astype(np.float64) / (n_last * dt_s)  # [N, 2]
    t = dt_s * np.arange(1, num_fut_steps + 1)  # [T]
    acc = np.linspace(g.accel_min, g.accel_max, g.num_accels)  # [A]
    y = v[:, None, None, 1] * t + 0.5 * acc[None, :, None] * t ** 2  # [N, A, T]
    s = np.clip(t / g.lat_ramp_s, 0.0, 1.0)
    ramp = s * s * (3 - 2 * s)  # smoothstep
    x0 = v[:, None, 0] * np.minimum(t, g.lat_keep_s)  # [N, T]
    offs = np.array([-g.lat_offset_m, g.lat_offset_m])
    x = x0[:, None, :] + offs[None, :, None] * ramp  # [N, 2, T]
    out = np.empty((hist.shape[0], 2, g.num_accels, num_fut_steps, 2))
    out[..., 0] = x[:, :, None, :]
    out[..., 1] = y[:, None, :, :]
    return out.reshape(hist.shape[0], g.k, num_fut_steps, 2).astype(np.float32)


def choose_grid(hist_val: np.ndarray, fut_val: np.ndarray, dt_s: float, candidates=CANDIDATES,
                rollout=None) -> tuple:
    """The candidate with the lowest minADE + minFDE at the last horizon on a validation split.

    ``rollout(hist, num_fut_steps, dt_s, spec) -> [N, K, T, 2]``: ``kinematic_grid`` (default)
    or ``ctra_grid`` (``choose_ctra``); each candidate needs a ``to_dict``."""
    rollout = rollout or kinematic_grid
    scores = []
    for g in candidates:
        ade, fde = min_ade_fde(rollout(hist_val, fut_val.shape[1], dt_s, g), fut_val)
        scores.append((ade[-1] + fde[-1], g, ade[-1], fde[-1]))
    best = min(scores, key=lambda r: r[0])
    return best[1], [dict(g.to_dict(), val_minADE_5s=a, val_minFDE_5s=f) for _, g, a, f in scores]


@dataclass(frozen=True)
class CtraSpec:
    """A CTRA grid: every (acceleration, turn rate) pair of ``accels`` x ``omegas``.

    ``relative_accel`` / ``relative_omega``: the values are offsets on top of the history's
    estimated acceleration / yaw rate now (c2ftp_runtime.domain.motion_now: the change
    between the last two seconds), else absolute values. ``heading``: the rollouts start
    along the last second's motion ("motion": omega = a = 0 is the CV of the last second's
    velocity) or along the target frame's +y ("frame": the heading the frame was built from,
    the lane direction where the tracks carry one; omega = a = 0 drives along the lane)."""
    accels: tuple = (-2.0, -1.0, 0.0, 1.0)  # m/s^2
    omegas: tuple = (0.0, -0.2, 0.2, -0.4, 0.4)  # rad/s, positive: to the left
    relative_accel: bool = False
    relative_omega: bool = False
    heading: str = "motion"

    @property
    def k(self) -> int:
        return len(self.accels) * len(self.omegas)

    def to_dict(self) -> dict:
        return {"accels": list(self.accels), "omegas": list(self.omegas), "relative_accel": self.relative_accel,
                "relative_omega": self.relative_omega, "heading": self.heading, "k": self.k}


def _lin(lo, hi, n):
    return tuple(float(v) for v in np.round(np.linspace(lo, hi, n), 4))


# searched on a validation split: 20-sample shapes of (accelerations x turn rates) from the
# issue's grid (first: a in {-2, -1, 0, 1} x omega in {0, +-0.2, +-0.4}) to the kinematic
# grid's (10 accelerations x two slight turns, the lateral offsets' counterpart), each with
# absolute values or offsets on the estimated rates, starting along the motion or the frame
_SHAPES = ([((-2.0, -1.0, 0.0, 1.0), w) for w in ((0.0, -0.2, 0.2, -0.4, 0.4), (0.0, -0.05, 0.05, -0.2, 0.2),
                                                   (0.0, -0.01, 0.01, -0.2, 0.2))]
           + [((-1.5, -0.5, 0.25, 1.0), w) for w in ((0.0, -0.2, 0.2, -0.4, 0.4), (0.0, -0.05, 0.05, -0.2, 0.2),
                                                      (0.0, -0.01, 0.01, -0.2, 0.2))]
           + [(_lin(-1.5, 1.0, 5), w) for w in ((-0.005, 0.005, -0.15, 0.15), (-0.01, 0.01, -0.25, 0.25))]
           + [(a, w) for a in (_lin(-1.5, 1.0, 10), _lin(-2.5, 1.5, 10)) for w in ((-0.005, 0.005), (-0.01, 0.01),
                                                                                  (-0.02, 0.02))])
CTRA_CANDIDATES = [CtraSpec(a, w, ra, rw, hd) for a, w in _SHAPES for hd in ("motion", "frame")
                   for ra, rw in ((False, False), (False, True), (True, True))]


def ctra_grid(hist: np.ndarray, num_fut_steps: int, dt_s: float, g: CtraSpec = CtraSpec()) -> np.ndarray:
    """hist [N, T_h, 2] -> [N, K, T_f, 2], K = len(accels) * len(omegas) (accel-major)."""
    hist = np.asarray(hist, np.float64)
    m = motion_now(hist, dt_s)
    acc = np.repeat(np.asarray(g.accels, np.float64), len(g.omegas))[None, :]  # [1, K]
    om = np.tile(np.asarray(g.omegas, np.float64), len(g.accels))[None, :]
    acc = acc + (m["accel"][:, None] if g.relative_accel else 0.0)
    om = om + (m["yaw_rate"][:, None] if g.relative_omega else 0.0)
    acc, om = np.broadcast_to(acc, (hist.shape[0], g.k)), np.broadcast_to(om, (hist.shape[0], g.k))
    speed, heading = ctra_state(hist, dt_s, acc, om, g.heading)
    # the rollout's per-sample present state: speed / heading [N, K] flattened to N * K rows
    out = ctra_rollout(speed.reshape(-1), heading.reshape(-1), acc.reshape(-1, 1), om.reshape(-1, 1),
                       num_fut_steps, dt_s)
    return out.reshape(hist.shape[0], g.k, num_fut_steps, 2).astype(np.float32)


def choose_ctra(hist_val: np.ndarray, fut_val: np.ndarray, dt_s: float, candidates=CTRA_CANDIDATES):
    """``choose_grid`` over CTRA candidates."""
    return choose_grid(hist_val, fut_val, dt_s, candidates, rollout=ctra_grid)


def miss_rate(samples: np.ndarray, fut: np.ndarray, threshold_m: float = 2.0) -> float:
    """Share of samples whose minFDE at the last step exceeds ``threshold_m``."""
    d = np.linalg.norm(np.asarray(samples, np.float64)[:, :, -1] - np.asarray(fut, np.float64)[:, None, -1], axis=-1)
    return float((d.min(axis=1) > threshold_m).mean())
