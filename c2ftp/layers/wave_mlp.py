"""Wave-MLP block on the 13 x 3 neighbour grid (phase-aware token mixing, Tang et al. 2022).

Channel-last ([N, rows, cols, C]): the paper's 1x1 convolutions are Linear layers and the
grouped token-mixing convolutions are written as sums of shifted slices, which is the same
arithmetic and far cheaper than convolution kernels on a 13 x 3 map.
"""
from __future__ import annotations

import torch
from torch import nn
from torch.nn import functional as F


class ChannelBatchNorm(nn.BatchNorm1d):
    """BatchNorm over the last (channel) axis of [N, ..., C]."""

    def forward(self, x):
        return super().forward(x.reshape(-1, x.shape[-1])).view(x.shape)


class AxisMixing(nn.Module):
    """Grouped token mixing along one grid axis: for every channel c,
    out[..., i, c] = sum_j w[j, c] * z_cos[..., i+j-p, c] + v[j, c] * z_sin[..., i+j-p, c] + b[c]
    (zero padding), i.e. Conv2d(2C, C, kernel, groups=C) on the Euler-expanded tokens."""

    def __init__(self, dim: int, kernel: int, axis: int):
        super().__init__()
        self.kernel, self.axis = kernel, axis  # axis 1: rows, axis 2: cols of [N, R, K, C]
        self.w_cos = nn.Parameter(torch.randn(kernel, dim) / kernel ** 0.5)
        self.w_sin = nn.Parameter(torch.randn(kernel, dim) / kernel ** 0.5)
        self.bias = nn.Parameter(torch.zeros(dim))

    def forward(self, z_cos, z_sin):
        p = self.kernel // 2
        pad = (0, 0, 0, 0, p, p) if self.axis == 1 else (0, 0, p, p, 0, 0)
        zc, zs = F.pad(z_cos, pad), F.pad(z_sin, pad)
        n = z_cos.shape[self.axis]
        out = self.bias
        for j in range(self.kernel):
            out = out + zc.narrow(self.axis, j, n) * self.w_cos[j] + zs.narrow(self.axis, j, n) * self.w_sin[j]
        return out


class PhaseAwareTokenMixing(nn.Module):
    """Tokens as waves: amplitude z by a channel FC, phase theta by FC + BN + ReLU, Euler
    expansion [z cos theta, z sin theta], token mixing along each grid axis, a channel FC
    branch, and a learned soft re-weighting of the three branches, then a projection."""

    def __init__(self, dim: int, rows: int = 13, cols: int = 3):
        super().__init__()
        kr, kc = min(7, rows | 1), min(3, cols | 1)
        self.amp_r, self.amp_c = nn.Linear(dim, dim), nn.Linear(dim, dim)
        self.phase_r = nn.Sequential(nn.Linear(dim, dim), ChannelBatchNorm(dim), nn.ReLU())
        self.phase_c = nn.Sequential(nn.Linear(dim, dim), ChannelBatchNorm(dim), nn.ReLU())
        self.mix_r = AxisMixing(dim, kr, axis=1)
        self.mix_c = AxisMixing(dim, kc, axis=2)
        self.fc_c = nn.Linear(dim, dim)
        self.reweight = nn.Sequential(nn.Linear(dim, dim // 4), nn.GELU(), nn.Linear(dim // 4, 3 * dim))
        self.proj = nn.Linear(dim, dim)

    def forward(self, x):  # [N, R, K, C]
        n, c = x.shape[0], x.shape[-1]
        zr, th_r = self.amp_r(x), self.phase_r(x)
        zc, th_c = self.amp_c(x), self.phase_c(x)
        r = self.mix_r(zr * torch.cos(th_r), zr * torch.sin(th_r))
        k = self.mix_c(zc * torch.cos(th_c), zc * torch.sin(th_c))
        f = self.fc_c(x)
        a = self.reweight((r + k + f).mean(dim=(1, 2))).view(n, 1, 1, c, 3).softmax(dim=-1)
        return self.proj(r * a[..., 0] + k * a[..., 1] + f * a[..., 2])


class WaveBlock(nn.Module):
    """x = x + PATM(BN(x)); x = x + MLP(BN(x)), MLP ratio ``mlp_ratio``; x [N, R, K, C]."""

    def __init__(self, dim: int, rows: int = 13, cols: int = 3, mlp_ratio: int = 4):
        super().__init__()
        self.norm1 = ChannelBatchNorm(dim)
        self.mix = PhaseAwareTokenMixing(dim, rows, cols)
        self.norm2 = ChannelBatchNorm(dim)
        self.mlp = nn.Sequential(nn.Linear(dim, mlp_ratio * dim), nn.GELU(), nn.Linear(mlp_ratio * dim, dim))

    def forward(self, x):
        x = x + self.mix(self.norm1(x))
        return x + self.mlp(self.norm2(x))
