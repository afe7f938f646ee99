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
