"""The K-sample kinematic grid: the bar any min-of-K model must clear (docs/DESIGN.md §5).

K constant-velocity futures over a grid of longitudinal accelerations x lateral offsets,
from the velocity over the last second; the lateral velocity is kept for ``lat_keep_s`` and
each lateral offset is reached with a smoothstep over ``lat_ramp_s``. Target frame, metres.
"""
from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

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


def choose_grid(hist_val: np.ndarray, fut_val: np.ndarray, dt_s: float, candidates=CANDIDATES) -> tuple[GridSpec, list]:
    """The candidate with the lowest minADE + minFDE at the last horizon on a validation split."""
    scores = []
    for g in candidates:
        ade, fde = min_ade_fde(kinematic_grid(hist_val, fut_val.shape[1], dt_s, g), fut_val)
        scores.append((ade[-1] + fde[-1], g, ade[-1], fde[-1]))
    best = min(scores, key=lambda r: r[0])
    return best[1], [dict(g.to_dict(), val_minADE_5s=a, val_minFDE_5s=f) for _, g, a, f in scores]


def miss_rate(samples: np.ndarray, fut: np.ndarray, threshold_m: float = 2.0) -> float:
    """Share of samples whose minFDE at the last step exceeds ``threshold_m``."""
    d = np.linalg.norm(np.asarray(samples, np.float64)[:, :, -1] - np.asarray(fut, np.float64)[:, None, -1], axis=-1)
    return float((d.min(axis=1) > threshold_m).mean())
