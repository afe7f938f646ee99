"""The numpy steps of the sample chain (sampling.draw_samples composes them; backends falls
back to them where no native core is built): the K samples' modes, their Latin-hypercube
strata, x = mu + L z, and the one check of a placement / noise name."""
from __future__ import annotations

import math
from functools import lru_cache

import numpy as np

from .errors import InputError

PLACEMENTS = ("top_mode", "by_probability")
NOISES = ("independent", "latin_hypercube")


def check_choice(name: str, value, allowed, error=InputError):
    """``value`` when it is one of ``allowed``, else ``error`` naming it and the allowed ones."""
    if value not in allowed:
        raise error(f"{name}={value!r}; expected one of {list(allowed)}")
    return value


def check_sampling(placement: str, noise: str, error=InputError, where: str = "") -> None:
    """The rule for a sample placement and noise (the runtime's, the bundle's, training's);
    ``where`` prefixes the names in the message (e.g. the manifest's "sampling.")."""
    check_choice(f"{where}placement", placement, PLACEMENTS, error)
    check_choice(f"{where}noise", noise, NOISES, error)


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


def sample_modes(probs: np.ndarray, k: int, placement: str = "top_mode") -> np.ndarray:
    """[B, K] int64: the mode each of a target's K samples is drawn from.

    "top_mode": all K from the most probable mode (the paper's Algorithm 1).
    "by_probability": mode m gets round(K p_m) samples by largest remainders (ties to the
    lower mode index), the modes in order of probability, so sample 0 is always from the
    most probable mode and a 30 % lane change gets 6 of 20 samples instead of none.
    """
    check_choice("placement", placement, PLACEMENTS)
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


def normal_quantile(p: float) -> float:
    """Phi^-1(p) for 0 < p < 1 by bisection on Phi(x) = (1 + erf(x / sqrt 2)) / 2 (to 1e-12)."""
    if not 0.0 < p < 1.0:
        raise InputError(f"p={p!r}; expected 0 < p < 1")
    if p >= 0.5:  # odd symmetry: exact 0 at the median, equal magnitudes either side
        return 0.0 if p == 0.5 else -normal_quantile(1.0 - p)
    lo, hi = -40.0, 40.0
    while hi - lo > 1e-12:
        mid = 0.5 * (lo + hi)
        if 0.5 * (1.0 + math.erf(mid / math.sqrt(2.0))) < p:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


@lru_cache(maxsize=8)
def stratum_table(k: int) -> np.ndarray:
    """[k + 1, k] float32: row n holds the n stratum midpoints Phi^-1((r + 0.5) / n), r < n
    (rows 0 and the unused tail are zero)."""
    t = np.zeros((k + 1, k), dtype=np.float64)
    for n in range(1, k + 1):
        t[n, :n] = [normal_quantile((r + 0.5) / n) for r in range(n)]
    return t.astype(np.float32)


def latin_hypercube(z: np.ndarray, modes: np.ndarray) -> np.ndarray:
    """Stratify independent normal pairs z [B, K, 2] within each (target, mode) group of
    ``modes`` [B, K] (sample_modes): on each axis the n samples of a group take the n
    stratum midpoints Phi^-1((r + 0.5) / n), r = the rank of the sample's own draw in its
    group -- a random permutation per axis, so the pairing of the two axes stays random.
    The K samples then cover each mode's Gaussian evenly instead of clumping: K independent
    draws leave gaps that a min-of-K metric pays for (docs/RESULTS.md, "Sample noise"). A group of one
    sits at its mode's mean. -> [B, K, 2] float32."""
    z = np.asarray(z, dtype=np.float32)
    modes = np.asarray(modes)
    b, k, _ = z.shape
    if modes.shape != (b, k):
        raise InputError(f"modes have shape {modes.shape}; expected {(b, k)}")
    table = stratum_table(k)
    rows = np.arange(b)[:, None]
    out = np.empty_like(z)
    for c in range(2):
        order = np.lexsort((z[..., c], modes), axis=-1)  # by mode, then by the draw
        sorted_modes = modes[rows, order]
        first = np.ones((b, k), dtype=bool)
        first[:, 1:] = sorted_modes[:, 1:] != sorted_modes[:, :-1]
        pos = np.arange(k)[None, :]
        start = np.maximum.accumulate(np.where(first, pos, 0), axis=1)  # group start in the order
        rank = pos - start
        # last index of each group (the roll wraps first[:, 0], always True, onto the end)
        ends = np.where(np.roll(first, -1, axis=1), pos, k)
        end = np.minimum.accumulate(ends[:, ::-1], axis=1)[:, ::-1]
        size = end - start + 1
        out[rows, order, c] = table[size, rank]
    return out
