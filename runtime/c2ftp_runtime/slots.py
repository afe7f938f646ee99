"""Neighbour slots: the occupied cells of the grid packed into S slots (numpy).

The graphs of a 1.1 bundle take neighbours as ``slot_nbrs`` [B, S, T_h, 2], ``slot_cell``
[B, S] int64 (cell index col * rows + row) and ``slot_mask`` [B, S] bool: each target's
occupied cells in ascending cell index, padded with (zeros, cell 0, False) to
S = max(1, the most occupied cells of any target in the call). S is never 0, so no graph
sees an empty axis. The torch twin is ``c2ftp.modules.slots.dense_to_slots``.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass
class Slots:
    nbrs: np.ndarray  # [B, S, T_h, 2] float32, zero at unused slots
    cell: np.ndarray  # [B, S] int64
    mask: np.ndarray  # [B, S] bool


def dense_to_slots(nbrs: np.ndarray, nbrs_mask: np.ndarray) -> Slots:
    """nbrs [B, C, T_h, 2] float32, nbrs_mask [B, C] bool -> Slots."""
    b, c = nbrs_mask.shape
    counts = nbrs_mask.sum(axis=1)
    s = max(1, int(counts.max())) if b else 1
    # stable sort of "absent" puts the present cells first, in ascending cell order
    order = np.argsort(~nbrs_mask, axis=1, kind="stable")[:, :s]
    mask = np.take_along_axis(nbrs_mask, order, axis=1)
    cell = np.where(mask, order, 0).astype(np.int64)
    rows = np.arange(b)[:, None]
    out = nbrs[rows, order]  # [B, S, T_h, 2]
    out[~mask] = 0.0
    return Slots(nbrs=np.ascontiguousarray(out, dtype=np.float32), cell=cell, mask=np.ascontiguousarray(mask))
