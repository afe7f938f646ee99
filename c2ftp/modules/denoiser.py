"""Refinement stage: context encoder + single-step noise estimator (docs/DESIGN.md §3)."""
from __future__ import annotations

import numpy as np
import torch
from torch import nn

from c2ftp.config import ModelConfig, check_model_config
from c2ftp.layers.attention import TransformerLayer
from c2ftp.layers.conditioning import ConcatSquashLinear, sinusoidal_positions, time_embedding
from c2ftp_runtime.featurize import DEFAULT_SPEC, FeatureSpec
from c2ftp_runtime.scheduler import Scheduler, linear_betas


def agent_features(hist, nbrs):
    """Per agent and step: [pos in target frame, pos - own current pos, displacement] ->
    tokens [B, 1 + 39, T_h * 6] (target first)."""
    agents = torch.cat([hist[:, None], nbrs], dim=1)  # [B, A, T_h, 2]
    rel = agents - agents[:, :, -1:]
    disp = torch.cat([torch.zeros_like(agents[:, :, :1]), agents[:, :, 1:] - agents[:, :, :-1]], dim=2)
    return torch.cat([agents, rel, disp], dim=-1).flatten(2)


class ContextEncoder(nn.Module):
    """One token per agent, Transformer with a padding mask over absent neighbours; the
    target's token plus its input embedding (residual) is the context chi [B, ctx_dim].
    The neighbours may be the 39 grid cells or the packed slots (``dense_to_slots``): with
    the padding mask both give the same chi."""

    def __init__(self, cfg: ModelConfig, spec: FeatureSpec = DEFAULT_SPEC):
        super().__init__()
        self.embed = nn.Linear(spec.num_hist_steps * 6, cfg.ctx_dim)
        self.layers = nn.ModuleList(TransformerLayer(cfg.ctx_dim, cfg.ctx_heads, cfg.ctx_ff_dim)
                                    for _ in range(cfg.ctx_layers))

    def forward(self, hist, nbrs, nbrs_mask):
        tokens = agent_features(hist, nbrs)
        key_mask = torch.cat([torch.ones_like(nbrs_mask[:, :1]), nbrs_mask], dim=1)
        x = e = self.embed(tokens)
        # absent tokens are zeroed so that their values cannot leak through any path
        x = x * key_mask[..., None].to(x.dtype)
        for layer in self.layers:
            x = layer(x, key_mask)
        return x[:, 0] + e[:, 0]


class NoiseEstimator(nn.Module):
    """eps_hat(y_t, chi, beta_t): [B, K, 25, 2], [B, ctx], [B] -> [B, K, 25, 2]; a Transformer
    over the 25 future steps of every sample (the authors' code, ``eps_kind="transformer"``)."""

    def __init__(self, cfg: ModelConfig, spec: FeatureSpec = DEFAULT_SPEC):
        super().__init__()
        cond = cfg.ctx_dim + 3
        d = cfg.eps_dim
        self.inp = ConcatSquashLinear(2, d, cond)
        self.register_buffer("pos", sinusoidal_positions(spec.num_fut_steps, d), persistent=False)
        self.layers = nn.ModuleList(TransformerLayer(d, cfg.eps_heads, cfg.eps_ff_dim)
                                    for _ in range(cfg.eps_layers))
        dims = (d,) + tuple(cfg.eps_head_dims) + (2,)
        self.head = nn.ModuleList(ConcatSquashLinear(a, b, cond) for a, b in zip(dims[:-1], dims[1:]))
        self.act = nn.SiLU()

    def forward(self, y, ctx, beta):
        b, k, tf, _ = y.shape
        c = torch.cat([ctx, time_embedding(beta)], dim=-1)  # [B, ctx+3]
        x = self.inp(y, c) + self.pos  # [B, K, T_f, d]
        x = x.reshape(b * k, tf, -1)
        for layer in self.layers:
            x = layer(x)
        x = x.view(b, k, tf, -1)
        for i, lin in enumerate(self.head):
            x = lin(x, c)
            if i < len(self.head) - 1:
                x = self.act(x)
        return x


class MlpNoiseEstimator(nn.Module):
    """eps_hat(y_t, chi, beta_t) with each noisy future as one vector (25 x 2 -> 50) through
    ConcatSquashLinear layers of widths ``eps_mlp_dims`` and SiLU (``eps_kind="mlp"``). The
    gates sigma(W_g c) and biases W_b c depend on the condition c = [chi, beta embedding]
    only, so they are computed once per target and step and broadcast over the K samples."""

    def __init__(self, cfg: ModelConfig, spec: FeatureSpec = DEFAULT_SPEC):
        super().__init__()
        cond = cfg.ctx_dim + 3
        flat = spec.num_fut_steps * 2
        dims = (flat,) + tuple(cfg.eps_mlp_dims) + (flat,)
        self.layers = nn.ModuleList(ConcatSquashLinear(a, b, cond) for a, b in zip(dims[:-1], dims[1:]))
        self.act = nn.SiLU()

    def forward(self, y, ctx, beta):
        c = torch.cat([ctx, time_embedding(beta)], dim=-1)  # [B, ctx+3]
        x = y.flatten(2)  # [B, K, 50]
        for i, lin in enumerate(self.layers):
            x = lin(x, c)
            if i < len(self.layers) - 1:
                x = self.act(x)
        return x.view(y.shape)


BASIS_KINDS = ("dct", "poly")


def basis_projection(n: int, r: int, kind: str = "poly") -> torch.Tensor:
    """[n, n] orthogonal projection P = Q Q^T onto r smooth functions of the n future steps
    t = 1..n (Q: their orthonormalised basis, by QR):
    "dct": the r lowest DCT-II components cos(pi (t - 0.5) j / n), j < r (j = 0 is a constant,
    which moves the first steps as much as the last);
    "poly": the anchored polynomials (t / n)^j, j = 1..r, zero at the present (t = 0), so that a
    correction grows from the target's current position like the motion itself."""
    t = torch.arange(1, n + 1, dtype=torch.float64)[:, None]
    j = torch.arange(r, dtype=torch.float64)[None, :]
    if kind == "dct":
        d = torch.cos(torch.pi * (t - 0.5) * j / n)
    elif kind == "poly":
        d = (t / n) ** (j + 1)
    else:
        raise ValueError(f"basis kind {kind!r}; expected one of {BASIS_KINDS}")
    q, _ = torch.linalg.qr(d)
    return (q @ q.T).to(torch.float32)


def flat_projection(proj: torch.Tensor) -> torch.Tensor:
    """[T, T] projection along the steps -> the same projection of a flattened future
    [.., T * 2] (step-major, axis-minor, as y.flatten(-2)), transposed for ``x @ it``: one
    [50, 50] GEMM per call instead of B * K tiny ones."""
    return torch.kron(proj, torch.eye(2, dtype=proj.dtype)).T.contiguous()


def build_estimator(cfg: ModelConfig, spec: FeatureSpec = DEFAULT_SPEC) -> nn.Module:
    check_model_config(cfg)
    return MlpNoiseEstimator(cfg, spec) if cfg.eps_kind == "mlp" else NoiseEstimator(cfg, spec)


class Denoiser(nn.Module):
    """Context encoder + noise estimator + schedule tables; futures live in y / scale."""

    def __init__(self, cfg: ModelConfig, spec: FeatureSpec = DEFAULT_SPEC, scale=(1.0, 1.0)):
        super().__init__()
        self.cfg = cfg
        self.context = ContextEncoder(cfg, spec)
        self.estimator = build_estimator(cfg, spec)
        self.scheduler = Scheduler(linear_betas(cfg.num_diffusion_steps, cfg.beta_start, cfg.beta_end),
                                   eta=cfg.eta)
        self.register_buffer("scale", torch.tensor(scale, dtype=torch.float32))
        # eps_basis > 0: every eps is projected onto the lowest DCT components (a buffer
        # rebuilt from the config, not saved: the same weights load with and without it)
        proj = basis_projection(spec.num_fut_steps, cfg.eps_basis, cfg.eps_basis_kind) if cfg.eps_basis else None
        self.register_buffer("eps_proj", None if proj is None else flat_projection(proj), persistent=False)
        self.register_buffer("betas", torch.tensor(self.scheduler.betas, dtype=torch.float32), persistent=False)
        self.register_buffer("alpha_bars", torch.tensor(self.scheduler.alpha_bars, dtype=torch.float32),
                             persistent=False)

    def eps(self, y, chi, beta):
        """The single-step noise estimate the bundle's estimator graph computes: [B, K, T, 2]."""
        e = self.estimator(y, chi, beta)
        if self.eps_proj is not None:  # along the steps, each axis: [B, K, T*2] @ [T*2, T*2]
            e = torch.matmul(e.flatten(-2), self.eps_proj).view(e.shape)
        return e

    def noise_loss(self, fut, chi, draws: int, generator=None):
        """Stage 1: E ||eps - eps_hat(sqrt(ab) y0 + sqrt(1-ab) eps, chi, beta_t)||^2."""
        b = fut.shape[0]
        y0 = (fut / self.scale)[:, None].expand(b, draws, -1, -1)
        t = torch.randint(0, self.cfg.num_diffusion_steps, (b,), device=fut.device, generator=generator)
        eps = torch.randn(y0.shape, device=fut.device, generator=generator)
        ab = self.alpha_bars[t][:, None, None, None]
        y_t = ab.sqrt() * y0 + (1 - ab).sqrt() * eps
        return ((self.eps(y_t, chi, self.betas[t]) - eps) ** 2).mean()

    def refine(self, samples_m, chi, steps: int, noise=None):
        """Reverse loop from y_tau = samples / scale. samples_m [B, K, 25, 2] (m) -> same."""
        y = samples_m / self.scale
        b = y.shape[0]
        for i, t in enumerate(self.scheduler.timesteps(steps)):
            a, bc, c = self.scheduler.coefficients(int(t))
            eps = self.eps(y, chi, self.betas[int(t)].expand(b))
            y = a * y - bc * eps
            if c != 0.0:
                y = y + c * noise[i]
        return y * self.scale
