"""Vanilla LSTM encoder-decoder baseline (no interaction)."""
from __future__ import annotations

import torch
from torch import nn


class VanillaLSTM(nn.Module):
    def __init__(self, embed_dim: int, enc_dim: int, num_fut_steps: int, pos_scale_m):
        """Sizes from the preset (``ModelConfig.embed_dim``, ``enc_dim``, ``pos_scale_m``) and
        the feature spec's horizon."""
        super().__init__()
        self.num_fut_steps = num_fut_steps
        self.register_buffer("pos_scale", torch.tensor(pos_scale_m, dtype=torch.float32), persistent=False)
        self.embed = nn.Sequential(nn.Linear(2, embed_dim), nn.ELU())
        self.enc = nn.LSTM(embed_dim, enc_dim, batch_first=True)
        self.dec = nn.LSTM(enc_dim, enc_dim, batch_first=True)
        self.out = nn.Linear(enc_dim, 2)

    def forward(self, hist):  # [B, T_h, 2] -> [B, T_f, 2]
        _, (h, _) = self.enc(self.embed(hist / self.pos_scale))
        x = h[-1][:, None].expand(-1, self.num_fut_steps, -1)
        return self.out(self.dec(x)[0]) * self.pos_scale
