"""Displacement metrics by horizon (numpy; metres). Horizons h = 1..5 s at 5 Hz."""
from __future__ import annotations

import numpy as np

STEPS_PER_S = 5
HORIZONS_S = (1, 2, 3, 4, 5)


def _ends(horizons=HORIZONS_S, steps_per_s=STEPS_PER_S):
    return [h * steps_per_s for h in horizons]


def rmse_by_horizon(pred, fut, horizons=HORIZONS_S):
    """pred, fut [N, T, 2] -> [len(horizons)]: sqrt(mean_N ||err at step 5h||^2)."""
    err2 = np.sum((np.asarray(pred, np.float64) - fut) ** 2, axis=-1)  # [N, T]
    return [float(np.sqrt(err2[:, e - 1].mean())) for e in _ends(horizons)]


def min_ade_fde(samples, fut, horizons=HORIZONS_S):
    """samples [N, K, T, 2], fut [N, T, 2] -> (minADE [H], minFDE [H]).

    minADE(h) = mean_N min_k mean_{t<=5h} ||.||; minFDE(h) = mean_N min_k ||.|| at 5h.
    """
    d = np.linalg.norm(np.asarray(samples, np.float64) - np.asarray(fut, np.float64)[:, None], axis=-1)
    ade, fde = [], []
    for e in _ends(horizons):
        ade.append(float(d[:, :, :e].mean(-1).min(-1).mean()))
        fde.append(float(d[:, :, e - 1].min(-1).mean()))
    return ade, fde


def constant_velocity(hist, num_fut_steps: int = 25):
    """hist [N, T_h, 2] -> [N, num_fut_steps, 2]: the last displacement repeated."""
    v = hist[:, -1] - hist[:, -2]
    k = np.arange(1, num_fut_steps + 1, dtype=np.float64)[None, :, None]
    return (hist[:, -1:, :] + k * v[:, None, :]).astype(np.float32)


def deterministic_report(pred, fut):
    ade, fde = min_ade_fde(pred[:, None], fut)
    return {"rmse": rmse_by_horizon(pred, fut), "minADE": ade, "minFDE": fde}
