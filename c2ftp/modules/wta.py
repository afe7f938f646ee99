"""The peer baseline of issue 22: a multiple-choice MLP trained winner-takes-all.

Input (every input the coarse module gets): the target history [16, 2], its velocity (last
displacement / dt), the 39 neighbour histories with the cells that are empty zeroed, and
the occupancy mask, positions and velocities divided by ``pos_scale_m`` -> ``layers`` x
``hidden`` ReLU -> K trajectories and K logits. Each trajectory is a per-step residual
velocity (in units of ``pos_scale_m`` per second) integrated on top of the constant-velocity
extrapolation of the last history step: zero residuals give exactly constant velocity.
"""
from __future__ import annotations

import torch
from torch import nn

from c2ftp_runtime.featurize import DEFAULT_SPEC, FeatureSpec

from .coarse import constant_velocity


def relu_mlp(dims) -> nn.Sequential:
    """Linear + ReLU for each consecutive pair of ``dims`` (in, hidden, ..., hidden)."""
    body = []
    for a, b in zip(dims[:-1], dims[1:]):
        body += [nn.Linear(a, b), nn.ReLU()]
    return nn.Sequential(*body)


def integrate(hist, residual, pos_scale, dt_s: float):
    """residual [B, K, T_f, 2] velocity residuals (units of ``pos_scale`` per second) ->
    trajectories [B, K, T_f, 2] in metres: constant velocity + the integrated residuals."""
    disp = residual * pos_scale * dt_s
    return constant_velocity(hist, residual.shape[2])[:, None] + torch.cumsum(disp, dim=2)


class WtaMlp(nn.Module):
    def __init__(self, k: int, hidden: int, layers: int, spec: FeatureSpec = DEFAULT_SPEC,
                 pos_scale_m=(1.0, 20.0), num_nbrs: int | None = None):
        super().__init__()
        self.k, self.spec = k, spec
        self.num_fut = spec.num_fut_steps
        self.num_nbrs = num_nbrs or spec.grid_rows * spec.grid_cols
        self.register_buffer("pos_scale", torch.tensor(pos_scale_m, dtype=torch.float32), persistent=False)
        t_h = spec.num_hist_steps
        self.in_dim = t_h * 2 + 2 + self.num_nbrs * t_h * 2 + self.num_nbrs
        dims = [self.in_dim] + [hidden] * layers
        self.body = relu_mlp(dims)
        self.traj_head = nn.Linear(dims[-1], k * self.num_fut * 2)
        self.logit_head = nn.Linear(dims[-1], k)

    def features(self, hist, nbrs, nbrs_mask):
        """-> [B, in_dim]: the scaled inputs, neighbour histories zero where the mask is False."""
        b = hist.shape[0]
        vel = (hist[:, -1] - hist[:, -2]) / self.spec.dt_s
        m = nbrs_mask.to(hist.dtype)
        nb = torch.where(nbrs_mask[:, :, None, None], nbrs, torch.zeros_like(nbrs)) / self.pos_scale
        return torch.cat([(hist / self.pos_scale).reshape(b, -1), vel / self.pos_scale,
                          nb.reshape(b, -1), m], dim=-1)

    def integrate(self, hist, residual):
        """``integrate`` with this model's position scale and step (metres out)."""
        return integrate(hist, residual, self.pos_scale, self.spec.dt_s)

    def forward(self, hist, nbrs, nbrs_mask):
        """hist [B, 16, 2], nbrs [B, 39, 16, 2], nbrs_mask [B, 39] -> (traj [B, K, 25, 2] metres,
        logits [B, K])."""
        h = self.body(self.features(hist, nbrs, nbrs_mask))
        res = self.traj_head(h).reshape(-1, self.k, self.num_fut, 2)
        return self.integrate(hist, res), self.logit_head(h)
