"""Multi-head self-attention and a post-norm Transformer encoder layer.

Written out (rather than nn.TransformerEncoder) so that the padding mask is explicit,
absent tokens provably change nothing, and the ONNX export is plain MatMul/Softmax.
"""
from __future__ import annotations

import math

import torch
from torch import nn

NEG_INF = -1e9


class MultiHeadSelfAttention(nn.Module):
    def __init__(self, dim: int, num_heads: int, head_dim: int | None = None, out_dim: int | None = None):
        super().__init__()
        self.num_heads = num_heads
        self.head_dim = head_dim or dim // num_heads
        inner = self.num_heads * self.head_dim
        self.qkv = nn.Linear(dim, 3 * inner)
        self.out = nn.Linear(inner, out_dim or dim)

    def forward(self, x: torch.Tensor, key_mask: torch.Tensor | None = None) -> torch.Tensor:
        """x [N, L, D]; key_mask [N, L] bool, True = attend (absent tokens are False)."""
        n, l, _ = x.shape
        q, k, v = self.qkv(x).view(n, l, 3, self.num_heads, self.head_dim).permute(2, 0, 3, 1, 4)
        scores = q @ k.transpose(-1, -2) / math.sqrt(self.head_dim)  # [N, H, L, L]
        if key_mask is not None:
            scores = scores.masked_fill(~key_mask[:, None, None, :], NEG_INF)
        att = scores.softmax(dim=-1)
        y = (att @ v).transpose(1, 2).reshape(n, l, self.num_heads * self.head_dim)
        return self.out(y)


class TransformerLayer(nn.Module):
    """Post-norm encoder layer: x = LN(x + MHA(x)); x = LN(x + FF(x))."""

    def __init__(self, dim: int, num_heads: int, ff_dim: int):
        super().__init__()
        self.attn = MultiHeadSelfAttention(dim, num_heads)
        self.norm1 = nn.LayerNorm(dim)
        self.ff = nn.Sequential(nn.Linear(dim, ff_dim), nn.GELU(), nn.Linear(ff_dim, dim))
        self.norm2 = nn.LayerNorm(dim)

    def forward(self, x, key_mask=None):
        x = self.norm1(x + self.attn(x, key_mask))
        return self.norm2(x + self.ff(x))
