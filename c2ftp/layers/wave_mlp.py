"""Wave-MLP block on the 13 x 3 neighbour grid (phase-aware token mixing, Tang et al. 2022).

Channel-last ([N, rows, cols, C]): the paper's 1x1 convolutions are Linear layers and the
grouped token-mixing convolutions are written as sums of shifted slices, which is the same
arithmetic and far cheaper than convolution kernels on a 13 x 3 map.

Two ways to evaluate the same block:
- ``forward`` on the whole grid (every cell, as the paper draws it);
- ``centre`` from the occupied cells only (``norm="layer"``): the model reads one cell, the
  target's; every per-cell operation of an empty cell (zero input) yields one constant,
  and the token mixing and the re-weighting mean are linear in the per-cell values, so the
  centre output is constants + a weighted sum over the occupied cells. Same numbers,
  O(occupied cells) instead of O(39). BatchNorm in training mode mixes statistics of
  every cell into every cell, so the exact shortcut needs a per-cell norm (LayerNorm).
"""
from __future__ import annotations

import torch
from torch import nn
from torch.nn import functional as F


class ChannelBatchNorm(nn.BatchNorm1d):
    """BatchNorm over the last (channel) axis of [N, ..., C]."""

    def forward(self, x):
        return super().forward(x.reshape(-1, x.shape[-1])).view(x.shape)


def channel_norm(kind: str, dim: int) -> nn.Module:
    if kind == "batch":
        return ChannelBatchNorm(dim)
    if kind == "layer":
        return nn.LayerNorm(dim)
    raise ValueError(f"norm {kind!r}; expected 'batch' or 'layer'")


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

    def cell_weights(self, rows: int, cols: int, at: tuple[int, int] | None):
        """(W_cos, W_sin) [rows * cols, C], cell index col * rows + row: the weight of each
        input cell in the output at cell ``at`` (row, col), or, with ``at=None``, in the sum
        of the outputs over all cells (zero padding: out-of-grid taps count nothing)."""
        p, dim = self.kernel // 2, self.w_cos.shape[1]
        n_axis = rows if self.axis == 1 else cols
        # tap j of output i reads input i + j - p; m[i, q, j] = 1 where that input is q
        i = torch.arange(n_axis)[:, None, None]
        q = torch.arange(n_axis)[None, :, None]
        j = torch.arange(self.kernel)[None, None, :]
        m = (q == i + j - p).to(self.w_cos.dtype)  # [out, in, taps]
        out = []
        for w in (self.w_cos, self.w_sin):
            per_pair = torch.einsum("oqj,jc->oqc", m, w)  # [out, in, C] along the axis
            grid = torch.zeros(rows, cols, dim, dtype=w.dtype)
            if at is None:
                along = per_pair.sum(0)  # [in, C]: all outputs of the input's own line
                grid = along[:, None, :].expand(rows, cols, dim) if self.axis == 1 \
                    else along[None, :, :].expand(rows, cols, dim)
            else:
                r0, c0 = at
                if self.axis == 1:
                    grid[:, c0] = per_pair[r0]
                else:
                    grid[r0, :] = per_pair[c0]
            out.append(grid.permute(1, 0, 2).reshape(rows * cols, dim))  # col-major cells
        return out[0], out[1]


class PhaseAwareTokenMixing(nn.Module):
    """Tokens as waves: amplitude z by a channel FC, phase theta by FC + norm + ReLU, Euler
    expansion [z cos theta, z sin theta], token mixing along each grid axis, a channel FC
    branch, and a learned soft re-weighting of the three branches, then a projection."""

    def __init__(self, dim: int, rows: int, cols: int, norm: str):
        super().__init__()
        self.rows, self.cols = rows, cols
        kr, kc = min(7, rows | 1), min(3, cols | 1)
        self.amp_r, self.amp_c = nn.Linear(dim, dim), nn.Linear(dim, dim)
        self.phase_r = nn.Sequential(nn.Linear(dim, dim), channel_norm(norm, dim), nn.ReLU())
        self.phase_c = nn.Sequential(nn.Linear(dim, dim), channel_norm(norm, dim), nn.ReLU())
        self.mix_r = AxisMixing(dim, kr, axis=1)
        self.mix_c = AxisMixing(dim, kc, axis=2)
        self.fc_c = nn.Linear(dim, dim)
        self.reweight = nn.Sequential(nn.Linear(dim, dim // 4), nn.GELU(), nn.Linear(dim // 4, 3 * dim))
        self.proj = nn.Linear(dim, dim)

    def waves(self, x):
        """Per-cell values [..., C] x5: rows-branch cos/sin, cols-branch cos/sin, channel FC.
        The five channel FCs on x run as one matmul (their weights stacked)."""
        fcs = (self.amp_r, self.phase_r[0], self.amp_c, self.phase_c[0], self.fc_c)
        w = torch.cat([f.weight for f in fcs], dim=0)
        b = torch.cat([f.bias for f in fcs], dim=0)
        zr, pr, zc, pc, f = F.linear(x, w, b).chunk(5, dim=-1)
        th_r = self.phase_r[2](self.phase_r[1](pr))
        th_c = self.phase_c[2](self.phase_c[1](pc))
        return zr * torch.cos(th_r), zr * torch.sin(th_r), zc * torch.cos(th_c), zc * torch.sin(th_c), f

    def combine(self, r, k, f, mean):
        """The re-weighted branches at some cells; ``mean`` [..., C] of r + k + f over all
        cells, r/k/f [..., cells..., C] (any cell axes between the leading ones and C).

        The re-weighting's 3C outputs are laid out channel-major (output c * 3 + j: branch j of
        channel c) and softmaxed over the 3 branches of each channel. That softmax is written
        out (max, exp, sum) over the three branches' logits, each from its own rows of the last
        Linear: the same numbers without a [..., C, 3] tensor, whose strided softmax and three
        gathers cost onnxruntime 9 % of the coarse graph at 64 targets (docs/RESULTS.md, Latency)."""
        c = mean.shape[-1]
        fc1, act, fc2 = self.reweight
        hidden = act(fc1(mean))
        w, b = fc2.weight.view(c, 3, -1), fc2.bias.view(c, 3)
        shape = tuple(mean.shape[:-1]) + (1,) * (r.dim() - mean.dim()) + (c,)
        logits = [F.linear(hidden, w[:, j], b[:, j]).view(shape) for j in range(3)]
        top = torch.maximum(torch.maximum(logits[0], logits[1]), logits[2])
        e = [torch.exp(v - top) for v in logits]
        return self.proj((r * e[0] + k * e[1] + f * e[2]) / (e[0] + e[1] + e[2]))

    def forward(self, x):  # [N, R, K, C]
        rc, rs, kc, ks, f = self.waves(x)
        r = self.mix_r(rc, rs)
        k = self.mix_c(kc, ks)
        return self.combine(r, k, f, (r + k + f).mean(dim=(1, 2)))


class WaveBlock(nn.Module):
    """x = x + PATM(N(x)); x = x + MLP(N(x)), MLP ratio ``mlp_ratio``; x [N, R, K, C]."""

    def __init__(self, dim: int, rows: int, cols: int, mlp_ratio: int, norm: str):
        super().__init__()
        self.norm_kind = norm
        self.norm1 = channel_norm(norm, dim)
        self.mix = PhaseAwareTokenMixing(dim, rows, cols, norm)
        self.norm2 = channel_norm(norm, dim)
        self.mlp = nn.Sequential(nn.Linear(dim, mlp_ratio * dim), nn.GELU(), nn.Linear(mlp_ratio * dim, dim))

    def forward(self, x):
        x = x + self.mix(self.norm1(x))
        return x + self.mlp(self.norm2(x))

    def centre_tables(self):
        """[8, cells, C]: weights of every input cell in (rows-branch cos, sin; cols-branch
        cos, sin) at the centre cell, then in the all-cells sums of the same four."""
        m = self.mix
        at = (m.rows // 2, m.cols // 2)
        return torch.stack([*m.mix_r.cell_weights(m.rows, m.cols, at), *m.mix_c.cell_weights(m.rows, m.cols, at),
                            *m.mix_r.cell_weights(m.rows, m.cols, None),
                            *m.mix_c.cell_weights(m.rows, m.cols, None)])

    def centre(self, x, cell, mask):
        """The block's output at the centre cell from the occupied cells only.

        x [..., S, C] the contents of S slots, cell [..., S] int64 their cell indices (col *
        rows + row) and mask [..., S] bool (False: an unused slot, whatever its x and cell),
        both broadcastable to x's leading axes -> [..., C];
        equal to ``forward(grid)[:, rows // 2, cols // 2]`` for the grid holding x at the
        occupied cells and zeros elsewhere.
        """
        if self.norm_kind != "layer":
            raise ValueError("WaveBlock.centre needs norm='layer' (BatchNorm mixes all cells)")
        m = self.mix
        n_cells, dim = m.rows * m.cols, x.shape[-1]
        keep = mask.to(x.dtype)[..., None]  # [..., S, 1]
        empty = self.norm1(x.new_zeros(1, dim))  # every empty cell's normalised input
        v_empty = [v[0] for v in m.waves(empty)]  # 5 x [C]
        v_slot = m.waves(self.norm1(x))  # 5 x [..., S, C]
        tables = self.centre_tables().to(x.dtype)  # [8, cells, C]
        w = tables[:, cell.clamp(0, n_cells - 1)] * keep  # [8, ..., S, C]; unused slots weigh 0
        tot = tables.sum(1)  # [8, C]: all cells empty
        q = []  # the (all cells empty) value + the occupied cells' departures from empty
        for i, (vs, ve) in enumerate(zip(v_slot[:4] * 2, v_empty[:4] * 2)):
            q.append(tot[i] * ve + (w[i] * (vs - ve)).sum(-2))  # [..., C]
        r_c = m.mix_r.bias + q[0] + q[1]
        k_c = m.mix_c.bias + q[2] + q[3]
        centre_cell = (m.cols // 2) * m.rows + m.rows // 2
        at_centre = (cell == centre_cell).to(x.dtype)[..., None] * keep  # [..., S, 1]
        f_c = v_empty[4] + (at_centre * (v_slot[4] - v_empty[4])).sum(-2)
        f_sum = n_cells * v_empty[4] + (keep * (v_slot[4] - v_empty[4])).sum(-2)
        mean = m.mix_r.bias + m.mix_c.bias + (q[4] + q[5] + q[6] + q[7] + f_sum) / n_cells
        x_c = (at_centre * x).sum(-2)
        x_c = x_c + m.combine(r_c, k_c, f_c, mean)
        return x_c + self.mlp(self.norm2(x_c))
