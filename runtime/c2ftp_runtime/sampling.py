"""The K coarse samples of each target (numpy twin of the training sampler): the chain
``draw_samples`` over the steps of sampling_numpy, done by c2ftp_runtime.backends (the native
core when built)."""
from __future__ import annotations

import numpy as np

from . import backends
from .errors import InputError
from .philox import standard_normal, target_normal  # noqa: F401  (standard_normal: re-exported)
from .sampling_numpy import (NOISES, PLACEMENTS, check_choice, check_sampling, latin_hypercube,  # noqa: F401
                             normal_quantile, sample_bivariate, sample_modes, stratum_table)


def trajectory_noise(seed: int, b: int, k: int, t: int, first_target: int = 0, normal=None) -> np.ndarray:
    """[B, K, T, 2] noise for K trajectory samples of targets first_target .. + B - 1: one
    standard-normal pair per sample, shared by its T steps, so that each sample is a smooth
    trajectory of the per-step Gaussians (mu_t + L_t z) rather than independent draws that
    jitter from step to step. Target g's pairs depend on (seed, g) alone (batch-invariant)."""
    z = (normal or target_normal)(seed, first_target, b, k * 2)
    return np.repeat(z.reshape(b, k, 1, 2), t, axis=2)  # (a broadcast copy: 20 x slower, the same values)


def mixture_mean(gauss: np.ndarray, probs: np.ndarray) -> np.ndarray:
    """The coarse mixture's mean sum_m P(m) mu_m: gauss [B, M, T, 5], probs [B, M] -> [B, T, 2]."""
    return np.einsum("bm,bmtc->btc", probs, gauss[..., :2])


def draw_samples(gauss: np.ndarray, probs: np.ndarray, k: int, placement: str, noise: str, seed: int,
                 first_target: int = 0, backend=None) -> np.ndarray:
    """The K coarse samples of each target, the one chain every caller uses (Predictor,
    parity, evaluation, the benchmark, the refinement stage's training):

    (1) modes: which mode each sample comes from (``sample_modes``: all from the top mode, or
        by probability); (2) one standard-normal pair per sample from Philox (seed, target
        first_target + i) alone, shared by its 25 steps; (3) with "latin_hypercube" the pairs
        stratified within each mode's samples; (4) x = mu + L z of the sample's mode.

    gauss [B, M, T, 5], probs [B, M] -> [B, K, T, 2] float32 (metres, target frame).
    ``backend``: the module holding sample_modes / latin_hypercube / sample_bivariate /
    target_normal (None: c2ftp_runtime.backends, the native core when built, else numpy;
    both give the same numbers)."""
    check_sampling(placement, noise)
    if not isinstance(k, (int, np.integer)) or isinstance(k, bool) or k < 1:
        raise InputError(f"k={k!r}; expected a positive integer")
    bk = backends if backend is None else backend
    b, _, tf, _ = gauss.shape
    z = trajectory_noise(seed, b, k, tf, first_target, normal=bk.target_normal)
    sm = None if placement == "top_mode" else bk.sample_modes(probs, k, placement)  # [B, K]
    if noise == "latin_hypercube":
        groups = sm if sm is not None else np.zeros((b, k), dtype=np.int64)
        z = np.repeat(bk.latin_hypercube(z[:, :, 0], groups)[:, :, None], tf, axis=2)
    if sm is None:
        g = gauss[np.arange(b), probs.argmax(axis=1)]  # [B, T, 5]
        return bk.sample_bivariate(np.ascontiguousarray(g), z)
    g = gauss[np.arange(b)[:, None], sm].reshape(b * k, tf, 5)
    return bk.sample_bivariate(np.ascontiguousarray(g), z.reshape(b * k, 1, tf, 2)).reshape(b, k, tf, 2)
