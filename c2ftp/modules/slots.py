"""Neighbour slots: the occupied cells of the 13 x 3 grid packed into S slots (torch).

The numpy twin used by the runtime is ``c2ftp_runtime.slots``; both order the occupied cells
by ascending cell index and pad with (zeros, cell 0, mask False) to S = max(1, most
occupied cells of any target in the batch). S >= 1 always, so no graph ever sees an empty
axis (onnxruntime aborted on a zero-length LSTM batch).
"""
from __future__ import annotations

import torch


def dense_to_slots(nbrs, nbrs_mask):
    """nbrs [B, C, T, 2], nbrs_mask [B, C] -> (slot_nbrs [B, S, T, 2], slot_cell [B, S] int64,
    slot_mask [B, S] bool)."""
    b, c = nbrs_mask.shape
    s = max(1, int(nbrs_mask.sum(1).max())) if b else 1
    # stable sort of "absent" puts the present cells first, in ascending cell order
    order = torch.sort((~nbrs_mask).to(torch.int8), dim=1, stable=True).indices[:, :s]
    slot_mask = torch.gather(nbrs_mask, 1, order)
    slot_cell = torch.where(slot_mask, order, torch.zeros_like(order))
    idx = order[:, :, None, None].expand(-1, -1, nbrs.shape[2], nbrs.shape[3])
    slot_nbrs = torch.gather(nbrs, 1, idx) * slot_mask[:, :, None, None].to(nbrs.dtype)
    return slot_nbrs, slot_cell, slot_mask


def slots_to_dense(values, slot_cell, slot_mask, num_cells: int):
    """values [B, S, ...] -> [B, num_cells, ...], zero where no slot is (a one-hot matmul:
    static shapes, no ScatterND in the exported graph)."""
    onehot = (slot_cell[..., None] == torch.arange(num_cells, device=slot_cell.device)) & slot_mask[..., None]
    flat = values.reshape(values.shape[0], values.shape[1], -1)
    out = torch.einsum("bsc,bsf->bcf", onehot.to(values.dtype), flat)
    return out.reshape((values.shape[0], num_cells) + values.shape[2:])
