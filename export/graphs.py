"""The three exported graphs as torch modules with the bundle's input/output names."""
from __future__ import annotations

import torch
from torch import nn

from c2ftp.modules.coarse import CoarseModule
from c2ftp.modules.denoiser import Denoiser


class CoarseGraph(nn.Module):
    """(hist [B,16,2], slot_nbrs [B,S,16,2], slot_cell [B,S] int64, slot_mask [B,S] bool)
    -> (gauss [B,6,25,5], mode_probs [B,6])."""

    inputs = ("hist", "slot_nbrs", "slot_cell", "slot_mask")
    outputs = ("gauss", "mode_probs")

    def __init__(self, coarse: CoarseModule):
        super().__init__()
        self.coarse = coarse

    def forward(self, hist, slot_nbrs, slot_cell, slot_mask):
        gauss, p_lat, p_lon = self.coarse.forward_slots(hist, slot_nbrs, slot_cell, slot_mask)
        return gauss, CoarseModule.mode_probs(p_lat, p_lon)


class ContextGraph(nn.Module):
    """(hist, slot_nbrs, slot_mask) -> context chi [B, ctx_dim]; run once per prediction."""

    inputs = ("hist", "slot_nbrs", "slot_mask")
    outputs = ("context",)

    def __init__(self, denoiser: Denoiser):
        super().__init__()
        self.context = denoiser.context

    def forward(self, hist, slot_nbrs, slot_mask):
        return self.context(hist, slot_nbrs, slot_mask)


class EstimatorGraph(nn.Module):
    """(y [B,K,25,2] in y/scale units, context [B,C], beta [B]) -> eps_hat [B,K,25,2]; one step."""

    inputs = ("y", "context", "beta")
    outputs = ("eps",)

    def __init__(self, denoiser: Denoiser):
        super().__init__()
        self.denoiser = denoiser

    def forward(self, y, context, beta):
        return self.denoiser.eps(y, context, beta)
