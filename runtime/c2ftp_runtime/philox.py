"""Philox4x32-10 counter-based generator + Box-Muller, written out in numpy.

Portable by construction: the same (seed, index) gives the same bits on any machine and in
the native C++ core (native/c2ftp_core.cpp), which implements the same arithmetic.

Normal number i of stream ``stream`` comes from Philox block n = i // 4, counter
(n mod 2^32, n >> 32, stream, 0), key (seed mod 2^32, seed >> 32). Per-target noise
(``target_normal``): normal i of target g uses block j = i // 4 with counter
(j, g mod 2^32, stream, 2^31 | g >> 32), so a target's noise depends on (seed, g) alone,
not on the batch it is predicted in. The block's words (w0, w1, w2, w3) give
two Box-Muller pairs: u1 = (w + 1) / 2^32 in (0, 1], u2 = w' / 2^32 in [0, 1),
r = sqrt(-2 ln u1), normals r cos(2 pi u2), r sin(2 pi u2), computed in float64 and
rounded to float32.
"""
from __future__ import annotations

import numpy as np

from .errors import InputError

M0, M1 = np.uint64(0xD2511F53), np.uint64(0xCD9E8D57)
W0, W1 = np.uint32(0x9E3779B9), np.uint32(0xBB67AE85)
ROUNDS = 10
MASK32 = np.uint64(0xFFFFFFFF)


def philox4x32(counter: np.ndarray, key: tuple[int, int]) -> np.ndarray:
    """counter [N, 4] uint32 -> [N, 4] uint32 random words."""
    c0, c1, c2, c3 = (counter[:, i].astype(np.uint64) for i in range(4))
    k0, k1 = np.uint32(key[0]), np.uint32(key[1])
    for r in range(ROUNDS):
        p0 = M0 * c0
        p1 = M1 * c2
        hi0, lo0 = p0 >> np.uint64(32), p0 & MASK32
        hi1, lo1 = p1 >> np.uint64(32), p1 & MASK32
        c0, c1, c2, c3 = (hi1 ^ c1 ^ np.uint64(k0)), lo1, (hi0 ^ c3 ^ np.uint64(k1)), lo0
        if r < ROUNDS - 1:
            k0 = np.uint32((int(k0) + int(W0)) & 0xFFFFFFFF)
            k1 = np.uint32((int(k1) + int(W1)) & 0xFFFFFFFF)
    return np.stack([c0, c1, c2, c3], axis=1).astype(np.uint32)


def _box_muller(ctr: np.ndarray, seed: int) -> np.ndarray:
    """[N, 4] counters -> [N * 4] float64 normals (two Box-Muller pairs per block)."""
    w = philox4x32(ctr, (seed & 0xFFFFFFFF, seed >> 32)).astype(np.float64)
    two32 = 4294967296.0
    u1 = (w[:, [0, 2]] + 1.0) / two32
    u2 = w[:, [1, 3]] / two32
    r = np.sqrt(-2.0 * np.log(u1))
    ang = 2.0 * np.pi * u2
    return np.stack([r * np.cos(ang), r * np.sin(ang)], axis=-1).reshape(-1)  # z0, z1 per pair


def _check_seed(seed: int) -> int:
    seed = int(seed)
    if not 0 <= seed < 2 ** 64:
        raise InputError(f"seed={seed}; expected an integer in [0, 2^64)")
    return seed


def standard_normal(seed: int, shape, stream: int = 0) -> np.ndarray:
    """float32 standard normals of ``shape`` for ``seed`` (0 <= seed < 2^64) and ``stream``
    (0 <= stream < 2^32)."""
    seed = _check_seed(seed)
    n = int(np.prod(shape))
    blocks = (n + 3) // 4
    idx = np.arange(blocks, dtype=np.uint64)
    ctr = np.zeros((blocks, 4), dtype=np.uint32)
    ctr[:, 0] = (idx & MASK32).astype(np.uint32)
    ctr[:, 1] = (idx >> np.uint64(32)).astype(np.uint32)
    ctr[:, 2] = np.uint32(stream)
    return _box_muller(ctr, seed)[:n].astype(np.float32).reshape(shape)


def target_normal(seed: int, first_target: int, n_targets: int, per_target: int, stream: int = 0) -> np.ndarray:
    """[n_targets, per_target] float32 normals; row r is target g = first_target + r and
    depends on (seed, stream, g) only (the runtime: stream 0 for the K samples, 1 + i for
    reverse step i's noise)."""
    seed = _check_seed(seed)
    blocks = (per_target + 3) // 4
    g = np.uint64(first_target) + np.arange(n_targets, dtype=np.uint64)
    ctr = np.zeros((n_targets, blocks, 4), dtype=np.uint32)
    ctr[:, :, 0] = np.arange(blocks, dtype=np.uint32)[None, :]
    ctr[:, :, 1] = (g & MASK32).astype(np.uint32)[:, None]
    ctr[:, :, 2] = np.uint32(stream)
    ctr[:, :, 3] = ((g >> np.uint64(32)) | np.uint64(1 << 31)).astype(np.uint32)[:, None]
    z = _box_muller(ctr.reshape(-1, 4), seed).reshape(n_targets, blocks * 4)
    return z[:, :per_target].astype(np.float32)
