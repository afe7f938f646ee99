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


def jerk(traj) -> np.ndarray:
    """Mean |third difference| over the steps of trajectories [..., T, 2] (m per step^3) ->
    [...]: the roughness a planner reading acceleration off a trajectory would see
    (the torch twin for training: c2ftp.training.objectives.jerk)."""
    t = np.asarray(traj, np.float64)
    d3 = t[..., 3:, :] - 3 * t[..., 2:-1, :] + 3 * t[..., 1:-2, :] - t[..., :-3, :]
    return np.linalg.norm(d3, axis=-1).mean(-1)


def constant_velocity(hist, num_fut_steps: int = 25):
    """hist [N, T_h, 2] -> [N, num_fut_steps, 2]: the last displacement repeated."""
    v = hist[:, -1] - hist[:, -2]
    k = np.arange(1, num_fut_steps + 1, dtype=np.float64)[None, :, None]
    return (hist[:, -1:, :] + k * v[:, None, :]).astype(np.float32)


def deterministic_report(pred, fut):
    ade, fde = min_ade_fde(pred[:, None], fut)
    return {"rmse": rmse_by_horizon(pred, fut), "minADE": ade, "minFDE": fde}


def mixture_nll(gauss, probs, fut, horizons=HORIZONS_S):
    """NLL (nats) of the truth under the coarse mixture at each horizon.

    gauss [N, M, T, 5] = (mu_x, mu_y, sigma_x, sigma_y, rho) per mode, probs [N, M] mode
    probabilities, fut [N, T, 2] -> [H]: mean_N -log sum_m p_m N(fut at 5h | mode m).
    """
    g = np.asarray(gauss, np.float64)
    p = np.asarray(probs, np.float64)
    f = np.asarray(fut, np.float64)
    out = []
    for e in _ends(horizons):
        mx, my, sx, sy, rho = (g[:, :, e - 1, i] for i in range(5))
        dx = (f[:, None, e - 1, 0] - mx) / sx
        dy = (f[:, None, e - 1, 1] - my) / sy
        one = np.maximum(1.0 - rho * rho, 1e-12)
        logn = -np.log(2 * np.pi * sx * sy * np.sqrt(one)) - (dx * dx + dy * dy - 2 * rho * dx * dy) / (2 * one)
        a = np.log(np.maximum(p, 1e-30)) + logn  # [N, M]
        top = a.max(axis=1, keepdims=True)
        out.append(float(-(top[:, 0] + np.log(np.exp(a - top).sum(axis=1))).mean()))
    return out


def maneuver_accuracy(probs, lat, lon, num_lon: int = 2) -> dict:
    """probs [N, lat * num_lon + lon] -> accuracy of the most probable lateral / longitudinal
    maneuver (marginals) and of the joint mode against the labels."""
    p = np.asarray(probs, np.float64).reshape(len(probs), -1, num_lon)
    lat_hat, lon_hat = p.sum(2).argmax(1), p.sum(1).argmax(1)
    mode_hat = np.asarray(probs).argmax(1)
    lat, lon = np.asarray(lat), np.asarray(lon)
    out = {"lat": float(np.mean(lat_hat == lat)), "lon": float(np.mean(lon_hat == lon)),
           "mode": float(np.mean(mode_hat == lat * num_lon + lon))}
    for name, i in (("keep", 0), ("left", 1), ("right", 2)):  # recall per lateral class
        sel = lat == i
        out[f"lat_recall_{name}"] = float(np.mean(lat_hat[sel] == i)) if sel.any() else None
    out["mode_ece"] = calibration_error(probs, lat * num_lon + lon)
    return out


def calibration_error(probs, label, bins: int = 10) -> float:
    """Expected calibration error of the most probable class (top-label ECE): the samples
    binned by their top probability into ``bins`` equal-width bins of [0, 1], and
    sum_b (n_b / N) |accuracy_b - mean confidence_b|. probs [N, C], label [N] int."""
    p = np.asarray(probs, np.float64)
    label = np.asarray(label)
    conf, hat = p.max(axis=1), p.argmax(axis=1)
    which = np.minimum((conf * bins).astype(np.int64), bins - 1)
    err = 0.0
    for b in range(bins):
        sel = which == b
        if sel.any():
            err += sel.mean() * abs(float(np.mean(hat[sel] == label[sel])) - float(conf[sel].mean()))
    return float(err)
