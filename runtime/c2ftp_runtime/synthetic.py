"""Synthetic targets that pass the runtime's plausibility checks (tests, benchmarks, the
``c2ftp-runtime bench`` default): no real data, known structure."""
from __future__ import annotations

import numpy as np


def scene_inputs(n=3, seed=0, present=0.2):
    """n synthetic targets that pass the runtime's plausibility checks: a random-walk
    history ending at (0, 0) and, in each occupied cell, a smooth neighbour track that ends
    inside its cell (target frame, metres)."""
    rng = np.random.default_rng(seed)
    hist = np.cumsum(rng.normal(0, 1, (n, 16, 2)), axis=1).astype(np.float32)
    hist -= hist[:, -1:]
    cells = np.arange(39)
    dx = (cells // 13 - 1) * 3.7 + rng.normal(0, 0.3, (n, 39))
    dy = (cells % 13 - 6) * 4.572 + rng.uniform(-2.2, 2.2, (n, 39))
    v = rng.normal(0, 1.0, (n, 39, 1, 2))
    steps = (np.arange(16) - 15)[None, None, :, None] * 0.2
    nbrs = (np.stack([dx, dy], axis=-1)[:, :, None, :] + v * steps).astype(np.float32)
    mask = rng.random((n, 39)) < present
    mask[:, 19] = False  # the target's own cell stays empty, as the featurizer keeps it
    nbrs[~mask] = 0
    return hist, nbrs, mask
