"""Coarse stage: the spatial-temporal interaction module (docs/DESIGN.md §2).

Neighbours enter as slots (``c2ftp.modules.slots``): only occupied cells are encoded, and
with ``social="sparse"`` the Wave-MLP block is evaluated at the target's cell only, from the
occupied cells (the one cell the model reads). ``forward`` takes the dense grid of the data
pipeline and packs it; ``forward_slots`` is what the exported graph runs.

Outputs for every one of the 6 maneuver modes (m = lat * num_lon + lon) a bivariate
Gaussian per future step, ``[B, 6, 25, 5]`` = (mu_x, mu_y, sigma_x, sigma_y, rho), with
sigma a standard deviation, plus P(lat) [B, 3] and P(lon) [B, 2].
"""
from __future__ import annotations

import torch
from torch import nn

from c2ftp.config import ConfigError, ModelConfig, check_model_config
from c2ftp.layers.attention import MultiHeadSelfAttention
from c2ftp.layers.wave_mlp import WaveBlock
from c2ftp.modules.kinematic_base import ctra_base
from c2ftp.modules.slots import dense_to_slots, slots_to_dense
from c2ftp_runtime.featurize import DEFAULT_SPEC, FeatureSpec


class MotionEncoder(nn.Module):
    """Shared Linear(2 -> embed) + ELU, LSTM(embed -> enc) over the history, all steps kept.

    The LSTMs here run time-major (``batch_first=False``, the layout of the ONNX LSTM op): the
    tracks are transposed before the embedding (2 values a step, not 32 or 64), so the exported
    graph holds no transposes of the LSTM's inputs and outputs."""

    def __init__(self, embed_dim: int, enc_dim: int):
        super().__init__()
        self.embed = nn.Sequential(nn.Linear(2, embed_dim), nn.ELU())
        self.lstm = nn.LSTM(embed_dim, enc_dim)

    def forward(self, tracks):  # [N, T_h, 2] -> [N, T_h, enc]
        return self.time_major(tracks.transpose(0, 1)).transpose(0, 1)

    def time_major(self, tracks):  # [T_h, N, 2] -> [T_h, N, enc]
        return self.lstm(self.embed(tracks))[0]



def constant_velocity(hist, num_fut_steps: int):
    """[B, T_h, 2] -> [B, T_f, 2]: the last history displacement repeated (the torch twin of
    c2ftp.metrics.trajectory.constant_velocity; the coarse means' and the WTA peer's base)."""
    v = hist[:, -1] - hist[:, -2]
    k = torch.arange(1, num_fut_steps + 1, dtype=hist.dtype, device=hist.device)
    return hist[:, -1:, :] + k[None, :, None] * v[:, None, :]

def spline_matrix(num_steps: int, knots) -> torch.Tensor:
    """[num_steps, len(knots) + 1]: the natural cubic spline through values at step 0 and at the
    future steps ``knots`` (increasing, the last = num_steps), evaluated at steps 1 .. num_steps,
    as a linear map of those values (column j: the spline through the j-th unit vector). Smooth
    to the second derivative, so a decoder stepping at the knots gives positions without jumps
    in acceleration. With x_0 = 0 < x_1 < .. < x_n the knots, h_i = x_{i+1} - x_i, the second
    derivatives M (M_0 = M_n = 0, natural) solve, for i = 1 .. n-1,
    h_{i-1} M_{i-1} + 2 (h_{i-1} + h_i) M_i + h_i M_{i+1} = 6 ((y_{i+1} - y_i) / h_i - (y_i - y_{i-1}) / h_{i-1})."""
    x = torch.tensor([0, *[int(k) for k in knots]], dtype=torch.float64)
    n = x.numel() - 1  # intervals
    h = x[1:] - x[:-1]
    eye = torch.eye(n + 1, dtype=torch.float64)
    mm = torch.zeros(n + 1, n + 1, dtype=torch.float64)  # y -> second derivatives
    if n > 1:
        a = torch.zeros(n - 1, n - 1, dtype=torch.float64)
        d = torch.zeros(n - 1, n + 1, dtype=torch.float64)
        for i in range(1, n):
            a[i - 1, i - 1] = 2.0 * (h[i - 1] + h[i])
            if i > 1:
                a[i - 1, i - 2] = h[i - 1]
            if i < n - 1:
                a[i - 1, i] = h[i]
            d[i - 1] = 6.0 * ((eye[i + 1] - eye[i]) / h[i] - (eye[i] - eye[i - 1]) / h[i - 1])
        mm[1:n] = torch.linalg.solve(a, d)
    t = torch.arange(1, num_steps + 1, dtype=torch.float64)
    k = torch.clamp(torch.searchsorted(x, t, right=False) - 1, 0, n - 1)  # each step's interval (x_k, x_k+1]
    hk = h[k][:, None]
    u, v = (x[k + 1][:, None] - t[:, None]), (t[:, None] - x[k][:, None])  # distances to the ends
    s = (mm[k] * u ** 3 / (6 * hk) + mm[k + 1] * v ** 3 / (6 * hk)
         + (eye[k] / hk - mm[k] * hk / 6) * u + (eye[k + 1] / hk - mm[k + 1] * hk / 6) * v)
    return s.float()


class CoarseModule(nn.Module):
    def __init__(self, cfg: ModelConfig, spec: FeatureSpec = DEFAULT_SPEC):
        super().__init__()
        check_model_config(cfg)
        self.cfg, self.spec = cfg, spec
        # True for ONNX export: every slot through the encoder (static shapes, same result);
        # False: only the occupied slots (gathered), cheaper in training
        self.encode_all_slots = False
        d = cfg.enc_dim
        self.encoder = MotionEncoder(cfg.embed_dim, d)
        norm = "layer" if cfg.social == "sparse" else "batch"
        self.wave = WaveBlock(d, spec.grid_rows, spec.grid_cols, cfg.wave_mlp_ratio, norm=norm)
        self.temporal = MultiHeadSelfAttention(d, cfg.attn_heads, cfg.attn_head_dim, out_dim=d)
        self.glu = nn.Sequential(nn.Linear(d, 2 * d), nn.GLU(dim=-1))
        self.norm = nn.LayerNorm(d)
        self.lat_head = nn.Linear(d, cfg.num_lat)
        self.lon_head = nn.Linear(d, cfg.num_lon)
        n_man = cfg.num_lat + cfg.num_lon
        knots = tuple(cfg.dec_knots)
        tf = spec.num_fut_steps
        if knots and (list(knots) != sorted(set(knots)) or knots[0] < 1 or knots[-1] != tf):
            raise ConfigError(f"dec_knots={list(knots)}; expected increasing future steps in 1..{tf} ending at {tf} "
                              "(or none: a decoder step per future step)")
        self.U = nn.Parameter(torch.zeros(spec.num_hist_steps, len(knots) or tf, n_man))
        self.dec_in = nn.Linear(d + n_man, cfg.dec_dim)
        self.dec = nn.LSTM(cfg.dec_dim, cfg.dec_dim)  # time-major (MotionEncoder)
        self.dec_out = nn.Linear(cfg.dec_dim, 5)
        if knots:  # [T_f, knots + 1]: the future steps from the knots (spline_matrix)
            self.register_buffer("spline", spline_matrix(tf, knots), persistent=False)
        lat = torch.arange(cfg.num_modes) // cfg.num_lon
        lon = torch.arange(cfg.num_modes) % cfg.num_lon
        onehots = torch.cat([nn.functional.one_hot(lat, cfg.num_lat),
                             nn.functional.one_hot(lon, cfg.num_lon)], dim=-1).float()
        self.register_buffer("mode_onehots", onehots, persistent=False)  # [M, 5]
        self.register_buffer("pos_scale", torch.tensor(cfg.pos_scale_m, dtype=torch.float32),
                             persistent=False)
        tf = spec.num_fut_steps
        self.register_buffer("ramp", torch.arange(1, tf + 1, dtype=torch.float32) / tf, persistent=False)

    def encode_slots(self, slot_nbrs, slot_mask):
        """[B, S, T_h, 2] -> [B, S, T_h, enc], zero at unused slots whatever their input."""
        return self.encode_slots_time_major(slot_nbrs, slot_mask).permute(1, 2, 0, 3)

    def encode_slots_time_major(self, slot_nbrs, slot_mask):
        """[B, S, T_h, 2] -> [T_h, B, S, enc] (``encode_slots`` time-major, as the LSTM returns it)."""
        b, n, th, _ = slot_nbrs.shape
        flat = slot_nbrs.reshape(b * n, th, 2).transpose(0, 1) / self.pos_scale  # [T_h, B * S, 2]
        keep = slot_mask.reshape(b * n)
        if self.encode_all_slots:
            enc = self.encoder.time_major(flat) * keep[None, :, None].to(flat.dtype)
        else:
            idx = keep.nonzero().squeeze(1)
            enc_p = self.encoder.time_major(flat.index_select(1, idx))
            enc = enc_p.new_zeros(th, b * n, enc_p.shape[-1]).index_copy(1, idx, enc_p)
        return enc.view(th, b, n, -1)

    def social(self, slot_nbrs, slot_cell, slot_mask):
        """Social encoding h^t: the Wave-MLP block's output at the target's cell per history
        step. slot_* as ``dense_to_slots`` returns them -> [B, T_h, enc]."""
        if self.cfg.social == "sparse":  # the centre reads [B, T_h, S, D]: one transpose from time-major
            enc = self.encode_slots_time_major(slot_nbrs, slot_mask).transpose(0, 1)
            return self.wave.centre(enc, slot_cell[:, None], slot_mask[:, None])
        return self.pool(self.encode_slots(slot_nbrs, slot_mask), slot_cell, slot_mask)

    def pool(self, enc, slot_cell, slot_mask):
        """Encoded slots [B, S, T_h, D] (zero where unused) -> social encoding [B, T_h, D]."""
        b, _, th, d = enc.shape
        if self.cfg.social == "sparse":
            return self.wave.centre(enc.transpose(1, 2), slot_cell[:, None], slot_mask[:, None])
        s = self.spec
        dense = slots_to_dense(enc, slot_cell, slot_mask, s.num_cells)  # [B, 39, T_h, D]
        # cell = col * rows + row -> grid [B, T_h, rows, cols, D]
        grid = dense.view(b, s.grid_cols, s.grid_rows, th, d).permute(0, 3, 2, 1, 4)
        grid = self.wave(grid.reshape(b * th, s.grid_rows, s.grid_cols, d))
        return grid[:, s.grid_rows // 2, s.grid_cols // 2].view(b, th, d)

    def forward(self, hist, nbrs, nbrs_mask):
        """hist [B,16,2], nbrs [B,39,16,2], nbrs_mask [B,39] bool ->
        (gauss [B,6,25,5], p_lat [B,3], p_lon [B,2])."""
        return self.forward_slots(hist, *dense_to_slots(nbrs, nbrs_mask))

    def context(self, hist, slot_nbrs, slot_cell, slot_mask):
        """The interaction context C = LN(GLU(attention(h_soc)) + h_self) [B, T_h, D] the heads
        and the decoder read (slot_* as ``dense_to_slots`` returns them)."""
        h_self = self.encoder(hist / self.pos_scale)  # [B, T_h, D]
        h_soc = self.social(slot_nbrs, slot_cell, slot_mask)
        return self.norm(self.glu(self.temporal(h_soc)) + h_self)

    def forward_slots(self, hist, slot_nbrs, slot_cell, slot_mask):
        """hist [B,16,2], slot_nbrs [B,S,16,2], slot_cell [B,S] int64, slot_mask [B,S] bool
        -> (gauss [B,6,25,5], p_lat [B,3], p_lon [B,2])."""
        ctx = self.context(hist, slot_nbrs, slot_cell, slot_mask)
        last = ctx[:, -1]
        p_lat = self.lat_head(last).softmax(-1)
        p_lon = self.lon_head(last).softmax(-1)
        w = torch.einsum("hfn,mn->mhf", self.U, self.mode_onehots).softmax(dim=1)  # [M, T_h, T_f / stride]
        out = self.decode(ctx, w)  # [B, M, T_f, 5]
        sc = self.pos_scale
        mu = out[..., :2] * sc
        if self.cfg.residual_ramp:
            mu = mu * self.ramp[:, None]
        if self.cfg.cv_residual:
            mu = mu + self.kinematic_base(hist)[:, None]
        gauss = torch.cat([mu, torch.exp(out[..., 2:4]) * sc, torch.tanh(out[..., 4:5])], dim=-1)
        return gauss, p_lat, p_lon

    def decode(self, ctx, w):
        """Context [B, T_h, D] and each mode's attention over the history w [M, T_h, T_f] ->
        decoder outputs [B, M, T_f, 5]. Mode m's decoder input at step f is
        dec_in([sum_h w[m, h, f] ctx_h, onehot_m]); the Linear is applied before the mixing, as
        sum_h w[m, h, f] (W_a ctx_h) + (W_b onehot_m + b) (the same map): T_h rows a target instead
        of M * T_f, and the mixing one GEMM. The LSTM's batch runs mode-major (row m * B + b),
        time-major (T_f, M * B, dec). With ModelConfig.dec_knots the LSTM takes one step per knot
        (w [M, T_h, knots]), each giving the 5 values at its knot's future step, and the T_f steps
        are the natural cubic spline through the knots and a start (spline_matrix): 0 for the
        means' residuals, the first knot's value for the spreads and the correlation."""
        b, th, d = ctx.shape
        m, _, tf = w.shape
        knotted = bool(self.cfg.dec_knots)
        w_ctx, w_mode = self.dec_in.weight[:, :d], self.dec_in.weight[:, d:]
        p = nn.functional.linear(ctx, w_ctx)  # [B, T_h, dec]
        mix = w.permute(2, 0, 1).reshape(tf * m, th)  # rows (f, m)
        x = (mix @ p.transpose(0, 1).reshape(th, -1)).view(tf, m, b, -1)  # [T_f, M, B, dec]
        x = x + nn.functional.linear(self.mode_onehots, w_mode, self.dec_in.bias)[None, :, None]
        h = self.dec(x.reshape(tf, m * b, -1))[0]  # [T_f, M * B, dec]
        out = self.dec_out(h).view(tf, m, b, 5).permute(2, 1, 0, 3)  # [B, M, T_f / s, 5]
        if not knotted:
            return out
        start = torch.cat([torch.zeros_like(out[:, :, :1, :2]), out[:, :, :1, 2:]], dim=-1)
        return torch.einsum("fk,bmkc->bmfc", self.spline, torch.cat([start, out], dim=2))

    def constant_velocity(self, hist):
        """[B, T_h, 2] -> [B, T_f, 2]: the last history displacement repeated (target frame)."""
        return constant_velocity(hist, self.spec.num_fut_steps)

    def kinematic_base(self, hist):
        """[B, T_h, 2] -> [B, T_f, 2]: the means' base (ModelConfig.kinematic_base)."""
        if self.cfg.kinematic_base in ("ctra", "ctrv"):
            return ctra_base(hist, self.spec.num_fut_steps, self.spec.dt_s, accel=self.cfg.kinematic_base == "ctra",
                             yaw_deadzone_rad_s=self.cfg.base_yaw_deadzone_rad_s)
        return self.constant_velocity(hist)

    @staticmethod
    def mode_probs(p_lat, p_lon):
        """P(mode) = P(lat) P(lon), [B, 6] in the order m = lat * num_lon + lon."""
        return (p_lat[:, :, None] * p_lon[:, None, :]).flatten(1)
