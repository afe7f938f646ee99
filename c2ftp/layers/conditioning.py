"""Conditioning layers of the noise estimator."""
from __future__ import annotations

import math

import torch
from torch import nn


class ConcatSquashLinear(nn.Module):
    """out = Linear(x) * sigmoid(Linear_g(c)) + Linear_b(c), c broadcast over x's middle axes.

    Evaluated as (x W^T) * g + s with g = sigmoid(Linear_g(c)) and s = b g + Linear_b(c), the
    layer's own bias b folded into the per-condition shift s ([B, out], once per target): one
    elementwise pass over the [B, ..., out] activations fewer (the estimator graph 3-6 % faster
    at 8-64 targets; a stacked GEMM of every layer's gate and shift measured no faster)."""

    def __init__(self, in_dim: int, out_dim: int, cond_dim: int):
        super().__init__()
        self.layer = nn.Linear(in_dim, out_dim)
        self.gate = nn.Linear(cond_dim, out_dim)
        self.bias = nn.Linear(cond_dim, out_dim, bias=False)

    def forward(self, x, c):
        """x [B, ..., in_dim]; c [B, cond_dim]."""
        gate = torch.sigmoid(self.gate(c))
        shift = self.layer.bias * gate + self.bias(c)
        for _ in range(x.dim() - 2):  # static unsqueezes: no shape arithmetic in the graph
            gate, shift = gate.unsqueeze(1), shift.unsqueeze(1)
        return nn.functional.linear(x, self.layer.weight) * gate + shift


def sinusoidal_positions(length: int, dim: int) -> torch.Tensor:
    """[length, dim] fixed sinusoidal position encoding (Vaswani et al. 2017)."""
    pos = torch.arange(length, dtype=torch.float32)[:, None]
    freq = torch.exp(torch.arange(0, dim, 2, dtype=torch.float32) * (-math.log(10000.0) / dim))
    pe = torch.zeros(length, dim)
    pe[:, 0::2] = torch.sin(pos * freq)
    pe[:, 1::2] = torch.cos(pos * freq[: dim // 2])
    return pe


def time_embedding(beta: torch.Tensor) -> torch.Tensor:
    """[B] -> [B, 3]: [beta, sin beta, cos beta] (docs/DESIGN.md §3)."""
    b = beta[:, None]
    return torch.cat([b, torch.sin(b), torch.cos(b)], dim=-1)
