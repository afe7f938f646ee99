"""Samples from the coarse bivariate Gaussians (numpy twin of the training sampler)."""
from __future__ import annotations

import numpy as np


def sample_bivariate(gauss: np.ndarray, z: np.ndarray) -> np.ndarray:
    """gauss [B, T, 5] = (mu_x, mu_y, sigma_x, sigma_y, rho), z [B, K, T, 2] standard normal
    -> [B, K, T, 2]: x = mu_x + sx z1, y = mu_y + sy (rho z1 + sqrt(1 - rho^2) z2)."""
    g = gauss[:, None]
    mx, my, sx, sy, rho = (g[..., i] for i in range(5))
    z1, z2 = z[..., 0], z[..., 1]
    out = np.empty(z.shape, dtype=np.float32)
    out[..., 0] = mx + sx * z1
    out[..., 1] = my + sy * (rho * z1 + np.sqrt(np.maximum(1.0 - rho * rho, 0.0)) * z2)
    return out


def standard_normal(seed: int, shape, stream: int = 0) -> np.ndarray:
    """The runtime's seeded noise: Philox4x32-10 + Box-Muller (philox.py), float32;
    identical in the native core."""
    from .philox import standard_normal as philox_normal
    return philox_normal(seed, shape, stream)


def trajectory_noise(seed: int, b: int, k: int, t: int, first_target: int = 0, normal=None) -> np.ndarray:
    """[B, K, T, 2] noise for K trajectory samples of targets first_target .. + B - 1: one
    standard-normal pair per sample, shared by its T steps, so that each sample is a smooth
    trajectory of the per-step Gaussians (mu_t + L_t z) rather than independent draws that
    jitter from step to step. Target g's pairs depend on (seed, g) alone (batch-invariant)."""
    from .philox import target_normal
    z = (normal or target_normal)(seed, first_target, b, k * 2)
    return np.ascontiguousarray(np.broadcast_to(z.reshape(b, k, 1, 2), (b, k, t, 2)))


PLACEMENTS = ("top_mode", "by_probability")


def sample_modes(probs: np.ndarray, k: int, placement: str = "top_mode") -> np.ndarray:
    """[B, K] int64: the mode each of a target's K samples is drawn from.

    "top_mode": all K from the most probable mode (the paper's Algorithm 1).
    "by_probability": mode m gets round(K p_m) samples by largest remainders (ties to the
    lower mode index), the modes in order of probability, so sample 0 is always from the
    most probable mode and a 30 % lane change gets 6 of 20 samples instead of none.
    """
    if placement not in PLACEMENTS:
        raise ValueError(f"placement {placement!r}; expected one of {PLACEMENTS}")
    probs = np.asarray(probs, dtype=np.float64)
    b, m = probs.shape
    top = probs.argmax(axis=1)
    if placement == "top_mode":
        return np.repeat(top[:, None], k, axis=1).astype(np.int64)
    share = probs / np.maximum(probs.sum(axis=1, keepdims=True), 1e-12) * k
    counts = np.floor(share).astype(np.int64)
    rest = k - counts.sum(axis=1)
    frac = share - counts
    # largest remainders first; a stable sort on -frac keeps ties in mode order
    order = np.argsort(-frac, axis=1, kind="stable")
    extra = np.arange(m)[None, :] < rest[:, None]
    np.add.at(counts, (np.repeat(np.arange(b), m), order.reshape(-1)), extra.reshape(-1).astype(np.int64))
    # (the most probable mode always gets one: its share is the largest, so it leads the
    # remainders whenever every share is below one)
    by_prob = np.argsort(-probs, axis=1, kind="stable")
    ends = np.cumsum(np.take_along_axis(counts, by_prob, axis=1), axis=1)  # [B, M]
    slot = (np.arange(k)[None, :, None] >= ends[:, None, :]).sum(axis=2)  # [B, K] position in by_prob
    return np.take_along_axis(by_prob, slot, axis=1).astype(np.int64)
