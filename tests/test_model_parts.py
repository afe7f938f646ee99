"""The torch model's small pieces: the noise estimator's conditioning layers, the vanilla
LSTM's scaling, the Wave-MLP block's branches and the coarse module's output
parameterisation and mode order, the denoiser's features and projections. Most answers are
written out by hand (closed forms, loops over indices, weights set to known values); the
Wave-MLP forward passes and the block are checked as compositions of their pieces (each
piece checked by hand), the vanilla LSTM by its scale equivariance. A wrong axis, sign,
gate or order fails here even where the exported graph (which runs the same code) would
agree with torch."""
from __future__ import annotations

import math
from dataclasses import replace

import pytest

torch = pytest.importorskip("torch")

from c2ftp.config import EDGE  # noqa: E402
from c2ftp.layers.conditioning import ConcatSquashLinear, sinusoidal_positions, time_embedding  # noqa: E402
from c2ftp.modules.vlstm import VanillaLSTM  # noqa: E402

from .test_sparse import grid_of  # noqa: E402


def test_concat_squash_linear_gates_and_shifts_every_sample_by_its_condition():
    torch.manual_seed(0)
    lin = ConcatSquashLinear(2, 3, 4)
    x = torch.randn(2, 5, 7, 2)  # [B, K, T, in]: the condition broadcasts over K and T
    c = torch.randn(2, 4)
    out = lin(x, c)
    assert out.shape == (2, 5, 7, 3)
    for b in range(2):
        gate = 1 / (1 + torch.exp(-(lin.gate.weight @ c[b] + lin.gate.bias)))
        shift = lin.bias.weight @ c[b]  # no bias of its own
        want = (x[b] @ lin.layer.weight.T + lin.layer.bias) * gate + shift
        assert torch.allclose(out[b], want, atol=1e-6)
    assert lin.bias.bias is None
    # [B, K, in] (the MLP estimator's flattened futures): one unsqueeze fewer, same rule
    x3 = torch.randn(2, 5, 2)
    gate = torch.sigmoid(c @ lin.gate.weight.T + lin.gate.bias)
    assert torch.allclose(lin(x3, c), (x3 @ lin.layer.weight.T + lin.layer.bias) * gate[:, None] + (c @ lin.bias.weight.T)[:, None],
                          atol=1e-6)


def test_sinusoidal_positions_by_hand():
    pe = sinusoidal_positions(4, 6)
    assert pe.shape == (4, 6)
    for p in range(4):
        for i in range(3):
            w = p / 10000 ** (2 * i / 6)
            assert float(pe[p, 2 * i]) == pytest.approx(math.sin(w), abs=1e-6)
            assert float(pe[p, 2 * i + 1]) == pytest.approx(math.cos(w), abs=1e-6)


def test_time_embedding_is_beta_and_its_sine_and_cosine():
    beta = torch.tensor([0.0, 0.5, 2.0])
    want = torch.tensor([[0.0, 0.0, 1.0], [0.5, math.sin(0.5), math.cos(0.5)], [2.0, math.sin(2.0), math.cos(2.0)]])
    assert torch.allclose(time_embedding(beta), want)


def test_vanilla_lstm_works_in_scaled_units_and_returns_metres():
    """The same weights with pos_scale s: forward(hist) = s * forward_unit(hist / s), and the
    horizon is num_fut_steps."""
    torch.manual_seed(1)
    m = VanillaLSTM(8, 12, 7, (2.0, 30.0)).eval()
    unit = VanillaLSTM(8, 12, 7, (1.0, 1.0)).eval()
    unit.load_state_dict(m.state_dict())
    hist = torch.randn(3, 16, 2) * torch.tensor([2.0, 30.0])
    with torch.no_grad():
        out, ref = m(hist), unit(hist / torch.tensor([2.0, 30.0])) * torch.tensor([2.0, 30.0])
    assert out.shape == (3, 7, 2)
    assert torch.allclose(out, ref, atol=1e-5)
    with torch.no_grad():
        # every sample is its own sequence (batch-first LSTMs): a sample's forecast is the same alone
        assert torch.allclose(m(hist[1:2]), out[1:2], atol=1e-6)
        # the step embedding is Linear + ELU: bounded below by -1 however negative the input
        m.embed[0].weight.copy_(torch.eye(8, 2)), m.embed[0].bias.zero_()
        e = m.embed(torch.tensor([[-50.0, 3.0]]))[0]
        assert float(e[0]) == pytest.approx(math.expm1(-50.0)) and float(e[1]) == pytest.approx(3.0)


# --- the Wave-MLP block (c2ftp.layers.wave_mlp) ---

def test_axis_mixing_is_a_grouped_convolution_with_zero_padding():
    from c2ftp.layers.wave_mlp import AxisMixing
    torch.manual_seed(2)
    n, rows, cols, ch = 2, 5, 3, 4
    zc, zs = torch.randn(n, rows, cols, ch), torch.randn(n, rows, cols, ch)
    for axis, kernel in ((1, 3), (2, 3), (1, 5)):
        mix = AxisMixing(ch, kernel, axis)
        with torch.no_grad():
            mix.bias.copy_(torch.randn(ch))
            out = mix(zc, zs)
        p = kernel // 2
        want = mix.bias.detach().expand(n, rows, cols, ch).clone()
        for i in range(rows):
            for k in range(cols):
                for j in range(kernel):
                    src = (i + j - p, k) if axis == 1 else (i, k + j - p)
                    if 0 <= src[0] < rows and 0 <= src[1] < cols:  # outside the grid: zero padding
                        want[:, i, k] += mix.w_cos[j].detach() * zc[:, src[0], src[1]] + \
                            mix.w_sin[j].detach() * zs[:, src[0], src[1]]
        assert torch.allclose(out, want, atol=1e-6), (axis, kernel)


def test_token_mixing_branches_by_hand():
    """waves: amplitude x (cos, sin) of the phase per axis, and the channel FC; combine: the
    softmax over the three branches per channel from the mean, then the projection."""
    from c2ftp.layers.wave_mlp import PhaseAwareTokenMixing
    torch.manual_seed(3)
    mix = PhaseAwareTokenMixing(8, rows=5, cols=3, norm="layer").eval()
    x = torch.randn(2, 5, 3, 8)
    with torch.no_grad():
        got = mix.waves(x)
        th_r, th_c = mix.phase_r(x), mix.phase_c(x)
        want = (mix.amp_r(x) * torch.cos(th_r), mix.amp_r(x) * torch.sin(th_r),
                mix.amp_c(x) * torch.cos(th_c), mix.amp_c(x) * torch.sin(th_c), mix.fc_c(x))
        for g, w in zip(got, want):
            assert torch.allclose(g, w, atol=1e-5)
        r, k, f = torch.randn(3, 2, 5, 3, 8).unbind(0)
        mean = torch.randn(2, 8)
        a = mix.reweight(mean).view(2, 8, 3).softmax(-1)  # [N, C, branch]
        hand = mix.proj(r * a[:, None, None, :, 0] + k * a[:, None, None, :, 1] + f * a[:, None, None, :, 2])
        assert torch.allclose(mix.combine(r, k, f, mean), hand, atol=1e-5)
        # forward: the rows branch mixes along rows, the cols branch along cols; mean over all cells
        rc, rs, kc, ks, f = mix.waves(x)
        r, k = mix.mix_r(rc, rs), mix.mix_c(kc, ks)
        assert torch.allclose(mix(x), mix.combine(r, k, f, (r + k + f).mean(dim=(1, 2))), atol=1e-5)
        assert not torch.allclose(mix(x), mix.combine(r, k, f, (r + k).mean(dim=(1, 2))), atol=1e-3)


def test_wave_block_is_two_residual_branches_each_after_its_own_norm():
    from c2ftp.layers.wave_mlp import WaveBlock
    torch.manual_seed(4)
    blk = WaveBlock(8, 5, 3, mlp_ratio=2, norm="layer").eval()
    x = torch.randn(2, 5, 3, 8)
    with torch.no_grad():
        for norm in (blk.norm1, blk.norm2):  # two different norms (fresh ones are alike)
            norm.weight.copy_(torch.rand(8) + 0.5), norm.bias.copy_(torch.randn(8))
        y = x + blk.mix(blk.norm1(x))
        assert torch.allclose(blk(x), y + blk.mlp(blk.norm2(y)), atol=1e-5)
        assert blk.mlp[0].out_features == 16  # mlp_ratio x dim
        blk.mix.proj.weight.zero_(), blk.mix.proj.bias.zero_()
        blk.mlp[2].weight.zero_(), blk.mlp[2].bias.zero_()
        assert torch.equal(blk(x), x)  # both branches zero: the identity


def test_channel_norms():
    from c2ftp.layers.wave_mlp import ChannelBatchNorm, channel_norm
    torch.manual_seed(5)
    x = torch.randn(4, 5, 3, 6) * 3 + 1
    bn = channel_norm("batch", 6).train()
    assert isinstance(bn, ChannelBatchNorm)
    flat = x.reshape(-1, 6)
    want = (flat - flat.mean(0)) / torch.sqrt(flat.var(0, unbiased=False) + bn.eps)
    assert torch.allclose(bn(x), want.view(x.shape), atol=1e-5)  # statistics over every cell of the batch
    ln = channel_norm("layer", 6)
    assert isinstance(ln, torch.nn.LayerNorm) and ln.normalized_shape == (6,)
    with pytest.raises(ValueError, match=r"norm 'group'; expected 'batch' or 'layer'"):
        channel_norm("group", 6)


# --- the coarse module's output parameterisation ---

def _constant_decoder(c, bias):
    with torch.no_grad():
        c.dec_out.weight.zero_()
        c.dec_out.bias.copy_(torch.tensor(bias))


def test_coarse_sigmas_are_exp_times_the_position_scale_and_rho_is_tanh():
    from c2ftp.modules.coarse import CoarseModule
    from .test_model import tensors
    sx, sy = 2.0, 20.0
    c = CoarseModule(replace(EDGE.model, cv_residual=False, residual_ramp=False, pos_scale_m=(sx, sy))).eval()
    _constant_decoder(c, [0.5, -1.0, math.log(2.0), math.log(3.0), math.atanh(0.25)])
    h, nb, m = tensors(2)
    with torch.no_grad():
        g, _, _ = c(h, nb, m)
    assert torch.allclose(g[..., 0], torch.full((2, 6, 25), 0.5 * sx), atol=1e-5)
    assert torch.allclose(g[..., 1], torch.full((2, 6, 25), -1.0 * sy), atol=1e-5)
    assert torch.allclose(g[..., 2], torch.full((2, 6, 25), 2.0 * sx), atol=1e-5)
    assert torch.allclose(g[..., 3], torch.full((2, 6, 25), 3.0 * sy), atol=1e-5)
    assert torch.allclose(g[..., 4], torch.full((2, 6, 25), 0.25), atol=1e-6)


def test_coarse_maneuver_heads_modes_and_their_order():
    from c2ftp.modules.coarse import CoarseModule
    from .test_model import tensors
    c = CoarseModule(EDGE.model).eval()
    with torch.no_grad():
        c.lat_head.weight.zero_(), c.lon_head.weight.zero_()
        c.lat_head.bias.copy_(torch.log(torch.tensor([1.0, 2.0, 3.0])))
        c.lon_head.bias.copy_(torch.log(torch.tensor([1.0, 3.0])))
        _, p_lat, p_lon = c(*tensors(2))
    assert torch.allclose(p_lat, torch.tensor([[1, 2, 3]] * 2) / 6.0, atol=1e-6)
    assert torch.allclose(p_lon, torch.tensor([[1, 3]] * 2) / 4.0, atol=1e-6)
    # mode m = lat * num_lon + lon: its one-hot and its probability
    for m in range(6):
        want = torch.zeros(5)
        want[m // 2], want[3 + m % 2] = 1, 1
        assert torch.equal(c.mode_onehots[m], want)
    probs = CoarseModule.mode_probs(p_lat, p_lon)
    assert torch.allclose(probs[0], torch.tensor([p_lat[0, m // 2] * p_lon[0, m % 2] for m in range(6)]))
    # the decoder's inputs differ by mode (its one-hot): a mode-dependent decoder separates them
    with torch.no_grad():
        g, _, _ = c(*tensors(2))
    assert not torch.allclose(g[:, 0], g[:, 1])


def test_coarse_constant_velocity_by_hand():
    from c2ftp.modules.coarse import CoarseModule
    c = CoarseModule(EDGE.model)
    hist = torch.zeros(1, 16, 2)
    hist[0, -2], hist[0, -1] = torch.tensor([0.1, 3.0]), torch.tensor([0.3, 7.0])
    cv = c.constant_velocity(hist)
    steps = torch.arange(1, 26, dtype=torch.float32)
    assert torch.allclose(cv[0, :, 0], 0.3 + 0.2 * steps) and torch.allclose(cv[0, :, 1], 7.0 + 4.0 * steps)


# --- the denoiser (c2ftp.modules.denoiser) ---

def test_agent_features_by_hand():
    from c2ftp.modules.denoiser import agent_features
    hist = torch.tensor([[[0.0, 0.0], [1.0, 2.0], [3.0, 5.0]]])  # [1, 3, 2]
    nbrs = torch.tensor([[[[10.0, 0.0], [10.0, 1.0], [11.0, 3.0]]]])  # [1, 1, 3, 2]
    tok = agent_features(hist, nbrs)
    assert tok.shape == (1, 2, 18)
    # per step: position, position - the agent's current one, displacement (0 at the first step)
    target = [0, 0, -3, -5, 0, 0, 1, 2, -2, -3, 1, 2, 3, 5, 0, 0, 2, 3]
    nbr = [10, 0, -1, -3, 0, 0, 10, 1, -1, -2, 0, 1, 11, 3, 0, 0, 1, 2]
    assert tok[0, 0].tolist() == target and tok[0, 1].tolist() == nbr


@pytest.mark.parametrize("kind", ["dct", "poly"])
def test_basis_projection_is_an_orthogonal_projection_onto_its_functions(kind):
    from c2ftp.modules.denoiser import basis_projection
    p = basis_projection(25, 4, kind).double()
    assert torch.allclose(p, p.T, atol=1e-6) and torch.allclose(p @ p, p, atol=1e-5)
    assert float(torch.trace(p)) == pytest.approx(4.0, abs=1e-4)
    t = torch.arange(1, 26, dtype=torch.float64)
    ones, quintic = torch.ones(25, dtype=torch.float64), (t / 25) ** 5
    if kind == "dct":  # the constant and the lowest cosines: cos(pi (t - 0.5) j / 25), j < 4
        for j in range(4):
            f = torch.cos(torch.pi * (t - 0.5) * j / 25)
            assert torch.allclose(p @ f, f, atol=1e-5)
        assert not torch.allclose(p @ torch.cos(torch.pi * (t - 0.5) * 4 / 25), torch.cos(torch.pi * (t - 0.5) * 4 / 25), atol=1e-2)
    else:  # (t / n)^j, j = 1..4: no constant
        for j in range(1, 5):
            f = (t / 25) ** j
            assert torch.allclose(p @ f, f, atol=1e-5), j
        assert not torch.allclose(p @ ones, ones, atol=1e-2) and not torch.allclose(p @ quintic, quintic, atol=1e-3)
    with pytest.raises(ValueError, match=r"basis kind 'fourier'; expected one of \('dct', 'poly'\)"):
        basis_projection(25, 4, "fourier")


def test_flat_projection_projects_each_axis_of_a_flattened_future():
    from c2ftp.modules.denoiser import basis_projection, flat_projection
    torch.manual_seed(6)
    p = basis_projection(25, 3, "dct")
    y = torch.randn(2, 4, 25, 2)
    got = (y.flatten(-2) @ flat_projection(p)).view(y.shape)
    want = torch.einsum("st,bktd->bksd", p, y)
    assert torch.allclose(got, want, atol=1e-5)


def test_denoiser_eps_is_projected_when_a_basis_is_set():
    from c2ftp.modules.denoiser import Denoiser, basis_projection
    torch.manual_seed(7)
    cfg = replace(EDGE.model, eps_basis=5, eps_basis_kind="dct")
    d = Denoiser(cfg).eval()
    y, chi, beta = torch.randn(2, 3, 25, 2), torch.randn(2, cfg.ctx_dim), torch.full((2,), 0.02)
    with torch.no_grad():
        raw = d.estimator(y, chi, beta)
        assert torch.allclose(d.eps(y, chi, beta), torch.einsum("st,bktd->bksd", basis_projection(25, 5, "dct"), raw),
                              atol=1e-5)
        plain = Denoiser(replace(cfg, eps_basis=0)).eval()
        plain.load_state_dict(d.state_dict())
        assert plain.eps_proj is None and torch.equal(plain.eps(y, chi, beta), raw)


def test_noise_loss_noises_the_scaled_future_at_a_drawn_step(monkeypatch):
    """y_t = sqrt(ab_t) fut / scale + sqrt(1 - ab_t) eps with t and eps drawn from the given
    generator (in that order), the estimator asked at beta_t, loss = mean (eps_hat - eps)^2."""
    from c2ftp.modules.denoiser import Denoiser
    cfg = EDGE.model
    d = Denoiser(cfg, scale=(2.0, 10.0)).eval()
    fut = torch.randn(3, 25, 2) * torch.tensor([2.0, 10.0])
    chi = torch.randn(3, cfg.ctx_dim)
    seen = {}

    def eps_hat(y_t, c, beta):
        seen.update(y_t=y_t, c=c, beta=beta)
        return torch.full_like(y_t, 0.5)
    monkeypatch.setattr(d, "eps", eps_hat)
    loss = d.noise_loss(fut, chi, draws=4, generator=torch.Generator().manual_seed(9))
    g = torch.Generator().manual_seed(9)
    t = torch.randint(0, cfg.num_diffusion_steps, (3,), generator=g)
    eps = torch.randn((3, 4, 25, 2), generator=g)
    ab = d.alpha_bars[t][:, None, None, None]
    y0 = (fut / torch.tensor([2.0, 10.0]))[:, None]
    assert torch.allclose(seen["y_t"], ab.sqrt() * y0 + (1 - ab).sqrt() * eps, atol=1e-6)
    assert torch.equal(seen["beta"], d.betas[t]) and seen["c"] is chi
    assert float(loss) == pytest.approx(float(((0.5 - eps) ** 2).mean()), rel=1e-6)


def test_context_is_the_targets_token_plus_its_embedding_and_ignores_absent_agents():
    """chi = token_0 after the layers + embed(features_0); with no layers 2 x embed(features_0).
    The target's token attends to present neighbours only."""
    from c2ftp.modules.denoiser import ContextEncoder, agent_features
    from .test_model import tensors
    torch.manual_seed(8)
    enc = ContextEncoder(EDGE.model).eval()
    h, nb, m = tensors(3)
    with torch.no_grad():
        e0 = enc.embed(agent_features(h, nb))[:, 0]
        chi = enc(h, nb, m)
        layers = enc.layers
        enc.layers = torch.nn.ModuleList()
        assert torch.allclose(enc(h, nb, m), 2 * e0, atol=1e-6)
        enc.layers = layers
        # the layers see the target first and the neighbours masked: junk in absent cells, no change
        junk = torch.where(m[:, :, None, None], nb, torch.full_like(nb, 77.0))
        assert torch.allclose(enc(h, junk, m), chi, atol=1e-5)
        # ... and a present neighbour matters (the target attends to it)
        m2 = m.clone()
        m2[:, 0] = True
        moved = nb.clone()
        moved[:, 0] += 5.0
        assert not torch.allclose(enc(h, moved, m2), enc(h, nb, m2), atol=1e-4)


@pytest.mark.parametrize("kind", ["mlp", "transformer"])
def test_noise_estimators_condition_every_sample_on_its_target(kind):
    """The K samples of one target share its condition [chi, beta embedding]: a sample's eps
    is the same alone, and another target's condition changes it. The MLP estimator is its
    ConcatSquashLinear layers with SiLU between (none after the last)."""
    from c2ftp.modules.denoiser import build_estimator
    torch.manual_seed(9)
    cfg = replace(EDGE.model, eps_kind=kind)
    est = build_estimator(cfg).eval()
    assert type(est).__name__ == {"mlp": "MlpNoiseEstimator", "transformer": "NoiseEstimator"}[kind]
    y, chi, beta = torch.randn(2, 4, 25, 2), torch.randn(2, cfg.ctx_dim), torch.tensor([0.01, 0.3])
    with torch.no_grad():
        out = est(y, chi, beta)
        assert out.shape == (2, 4, 25, 2)
        assert torch.allclose(est(y[:, 2:3], chi, beta), out[:, 2:3], atol=1e-5)  # samples are independent
        assert torch.allclose(est(y[1:], chi[1:], beta[1:]), out[1:], atol=1e-5)  # so are targets
        assert not torch.allclose(est(y, chi.flip(0), beta), out, atol=1e-4)
        assert not torch.allclose(est(y, chi, beta.flip(0)), out, atol=1e-4)  # the step matters too
        # the future steps are told apart (positions in the transformer, flattening in the MLP):
        # a future at one point for all 25 steps gets a different eps at different steps
        flat = est(torch.ones(1, 1, 25, 2), chi[:1], beta[:1])
        assert not torch.allclose(flat[0, 0, 0], flat[0, 0, 12], atol=1e-4)
        if kind == "mlp":
            c = torch.cat([chi, time_embedding(beta)], dim=-1)
            x = y.flatten(2)
            for i, lin in enumerate(est.layers):
                x = lin(x, c)
                x = torch.nn.functional.silu(x) if i < len(est.layers) - 1 else x
            assert torch.allclose(out, x.view(y.shape), atol=1e-5)
            assert [lin.layer.out_features for lin in est.layers] == [*cfg.eps_mlp_dims, 50]


def test_coarse_decoder_reads_the_context_weighted_over_history_per_mode():
    """softmax over the history steps of U . one-hot(mode) weights the context C; the decoder
    LSTM's input of mode m at every future step is dec_in([that weighted context, one-hot(m)])
    (its batch mode-major, time-major); the maneuver heads read C at the last history step;
    the encoder reads positions / pos_scale."""
    from c2ftp.modules.coarse import CoarseModule
    from .test_model import tensors
    torch.manual_seed(10)
    c = CoarseModule(replace(EDGE.model, pos_scale_m=(2.0, 20.0))).eval()
    seen = {}
    c.norm.register_forward_hook(lambda mod, inp, out: seen.update(ctx=out))
    c.dec.register_forward_pre_hook(lambda mod, inp: seen.update(dec_x=inp[0]))
    enc_in = []
    c.encoder.embed.register_forward_pre_hook(lambda mod, inp: enc_in.append(inp[0]))
    h, nb, m = tensors(2)
    d = EDGE.model.enc_dim
    onehot = c.mode_onehots[None, :, None, :].expand(2, -1, 25, -1)

    def lstm_input(weighted):  # [B, 6, 25, D] weighted contexts -> the LSTM input [25, 6 * B, dec]
        x = c.dec_in(torch.cat([weighted, onehot], dim=-1))  # [B, 6, 25, dec]
        return x.permute(2, 1, 0, 3).reshape(25, 12, -1)

    with torch.no_grad():
        _, p_lat, p_lon = c(h, nb, m)  # U is zero at initialisation: uniform weights over the 16 steps
        ctx, x = seen["ctx"], seen["dec_x"]
        assert torch.allclose(enc_in[0], (h / torch.tensor([2.0, 20.0])).transpose(0, 1))
        from c2ftp.modules.slots import dense_to_slots
        s_nbrs, _, s_mask = dense_to_slots(nb, m)  # the occupied slots' histories, scaled alike
        assert torch.allclose(enc_in[1], (s_nbrs[s_mask] / torch.tensor([2.0, 20.0])).transpose(0, 1))
        assert torch.allclose(p_lat, c.lat_head(ctx[:, -1]).softmax(-1), atol=1e-6)
        assert torch.allclose(p_lon, c.lon_head(ctx[:, -1]).softmax(-1), atol=1e-6)
        assert x.shape == (25, 12, EDGE.model.dec_dim)
        assert torch.allclose(x, lstm_input(ctx.mean(1)[:, None, None, :].expand(-1, 6, 25, -1)), atol=1e-5)
        # the left-lane-change entry of U at history step 3 for future step 7: the modes with
        # lat = left (m = 2, 3) read C at step 3 there, the others still the mean
        c.U.zero_()
        c.U[3, 7, 1] = 100.0
        c(h, nb, m)
        x = seen["dec_x"]
        want = ctx.mean(1)[:, None, None, :].expand(-1, 6, 25, -1).clone()
        want[:, 2:4, 7] = ctx[:, None, 3]
        assert torch.allclose(x, lstm_input(want), atol=1e-4)
        assert not torch.allclose(x, lstm_input(ctx.mean(1)[:, None, None, :].expand(-1, 6, 25, -1)), atol=1e-3)


def test_coarse_sizes_come_from_the_config_and_buffers_stay_out_of_the_checkpoint():
    from c2ftp.modules.coarse import CoarseModule
    from .test_model import tensors
    torch.manual_seed(11)
    cfg = replace(EDGE.model, wave_mlp_ratio=3, attn_heads=2, attn_head_dim=5)
    c = CoarseModule(cfg).eval()
    d = cfg.enc_dim
    assert c.wave.mlp[0].out_features == 3 * d and c.wave.norm_kind == "layer"  # sparse: per-cell LayerNorm
    assert (c.temporal.num_heads, c.temporal.head_dim, c.temporal.out.out_features) == (2, 5, d)
    assert CoarseModule(replace(cfg, social="dense")).wave.norm_kind == "batch"  # the paper's BatchNorm
    # constants rebuilt from the config, not weights: a checkpoint holds none of them
    assert not {"mode_onehots", "pos_scale", "ramp"} & set(c.state_dict())
    # every target is its own sequence in the LSTMs' batch: alone it gets the same Gaussians
    h, nb, m = tensors(3)
    with torch.no_grad():
        g, _, _ = c(h, nb, m)
        g1, _, _ = c(h[1:2], nb[1:2], m[1:2])
    assert torch.allclose(g1, g[1:2], atol=1e-5)


@pytest.mark.parametrize("rows,cols,kr,kc", [(13, 3, 7, 3), (5, 5, 5, 3), (4, 2, 5, 3), (9, 1, 7, 1)])
def test_token_mixing_kernels_axes_and_reweighting(rows, cols, kr, kc):
    """Kernels: the odd size at or above the axis length, at most 7 along rows and 3 along
    cols; rows mix along axis 1, cols along axis 2; the re-weighting MLP is Linear-GELU-Linear."""
    from c2ftp.layers.wave_mlp import PhaseAwareTokenMixing
    mix = PhaseAwareTokenMixing(8, rows, cols, "layer")
    assert (mix.mix_r.kernel, mix.mix_c.kernel) == (kr, kc)
    assert (mix.mix_r.axis, mix.mix_c.axis) == (1, 2)
    assert [type(x).__name__ for x in mix.reweight] == ["Linear", "GELU", "Linear"]
    assert isinstance(mix.phase_r[1], torch.nn.LayerNorm) and isinstance(mix.phase_c[1], torch.nn.LayerNorm)


def test_axis_mixing_starts_at_unit_variance_per_output():
    """w_cos, w_sin ~ N(0, 1 / kernel): a sum over the kernel's taps keeps unit variance."""
    from c2ftp.layers.wave_mlp import AxisMixing
    torch.manual_seed(12)
    mix = AxisMixing(20000, 7, 1)
    for w in (mix.w_cos, mix.w_sin):
        assert float(w.detach().std()) == pytest.approx(7 ** -0.5, rel=0.02)


def test_wave_centre_on_another_grid_and_with_out_of_range_unused_cells():
    """On a 5 x 5 grid the centre is cell (2, 2) = 2 * 5 + 2; unused slots may hold any cell
    index, inside the grid or not."""
    from c2ftp.layers.wave_mlp import WaveBlock
    torch.manual_seed(13)
    blk = WaveBlock(8, 5, 5, 2, "layer").eval()
    with torch.no_grad():
        for p in blk.parameters():
            p.add_(torch.randn_like(p) * 0.3)
    x = torch.randn(3, 4, 8)
    cell = torch.tensor([[12, 0, 24, 7], [12, 3, 18, 21], [1, 2, 3, 4]])
    mask = torch.tensor([[True, True, True, False], [True, False, True, True], [False, True, True, False]])
    with torch.no_grad():
        dense = blk(grid_of(x, cell, mask, 5, 5))[:, 2, 2]
        got = blk.centre(x, cell, mask)
        assert torch.allclose(got, dense, atol=1e-4)
        wild = cell.clone()
        wild[0, 3], wild[1, 1], wild[2, 0] = -5, 100, 25
        assert torch.equal(blk.centre(x, wild, mask), got)


def test_transformer_estimator_without_its_layers_is_positions_then_the_head():
    """x = inp(y, c) + sinusoidal positions, the eps_layers Transformer layers, then the
    ConcatSquashLinear head with SiLU between its layers (none after the last)."""
    from c2ftp.modules.denoiser import NoiseEstimator
    torch.manual_seed(14)
    cfg = replace(EDGE.model, eps_kind="transformer")
    est = NoiseEstimator(cfg).eval()
    assert len(est.layers) == cfg.eps_layers >= 1
    y, chi, beta = torch.randn(2, 3, 25, 2), torch.randn(2, cfg.ctx_dim), torch.tensor([0.02, 0.2])
    est.layers = torch.nn.ModuleList()
    with torch.no_grad():
        c = torch.cat([chi, time_embedding(beta)], dim=-1)
        x = est.inp(y, c) + sinusoidal_positions(25, cfg.eps_dim)
        for i, lin in enumerate(est.head):
            x = lin(x, c)
            x = torch.nn.functional.silu(x) if i < len(est.head) - 1 else x
        assert len(est.head) >= 2 and torch.allclose(est(y, chi, beta), x, atol=1e-5)


def test_denoiser_tables_and_the_noise_term_of_the_reverse_loop(monkeypatch):
    """The scheduler takes the config's eta; only the scale is a weight of the checkpoint;
    with eta > 0 each reverse step adds c_t z_t (z passed in), here with a zero eps."""
    from c2ftp.modules.denoiser import Denoiser
    cfg = replace(EDGE.model, eta=0.5, eps_basis=4)
    d = Denoiser(cfg, scale=(2.0, 10.0)).eval()
    assert d.scheduler.eta == 0.5
    assert set(d.state_dict()) & {"scale", "betas", "alpha_bars", "eps_proj"} == {"scale"}
    assert "estimator.pos" not in Denoiser(replace(cfg, eps_kind="transformer")).state_dict()  # rebuilt, not saved
    monkeypatch.setattr(d, "eps", lambda y, chi, beta: torch.zeros_like(y))
    torch.manual_seed(15)
    samples = torch.randn(1, 2, 25, 2) * torch.tensor([2.0, 10.0])
    noise = torch.randn(3, 1, 2, 25, 2)
    got = d.refine(samples, torch.zeros(1, cfg.ctx_dim), steps=3, noise=noise)
    y = samples / torch.tensor([2.0, 10.0])
    for i, t in enumerate(d.scheduler.timesteps(3)):
        a, _, c = d.scheduler.coefficients(int(t))
        assert c > 0
        y = a * y + c * noise[i]
    assert torch.allclose(got, y * torch.tensor([2.0, 10.0]), atol=1e-5)


def test_coarse_context_is_the_normed_sum_of_social_attention_and_own_motion():
    """C = LayerNorm(GLU(attention(h_soc)) + h_self), h_self the motion encoder (Linear + ELU,
    LSTM) of the target's own history; the dense pool reads the grid's centre cell (6, 1)."""
    from c2ftp.modules.coarse import CoarseModule
    from .test_model import tensors
    torch.manual_seed(16)
    c = CoarseModule(EDGE.model).eval()
    seen = {}
    c.glu.register_forward_hook(lambda mod, inp, out: seen.update(glu=out))
    c.norm.register_forward_pre_hook(lambda mod, inp: seen.update(norm_in=inp[0]))
    h, nb, m = tensors(2)
    with torch.no_grad():
        c(h, nb, m)
        h_self = c.encoder(h / c.pos_scale)
        assert torch.allclose(seen["norm_in"], seen["glu"] + h_self, atol=1e-5)
        assert isinstance(c.encoder.embed[1], torch.nn.ELU)
        # the dense pool: the Wave-MLP block on the full grid, read at row 6, col 1
        dense = CoarseModule(replace(EDGE.model, social="dense")).eval()
        enc = torch.randn(2, 4, 16, EDGE.model.enc_dim)
        cell = torch.tensor([[19, 0, 5, 38], [19, 20, 7, 1]])
        mask = torch.tensor([[True, True, False, True], [True, True, True, False]])
        grid = torch.stack([grid_of(enc[:, :, t], cell, mask) for t in range(16)], dim=1)  # [B, T_h, 13, 3, D]
        want = dense.wave(grid.flatten(0, 1))[:, 6, 1].view(2, 16, -1)
        assert torch.allclose(dense.pool(enc * mask[..., None, None], cell, mask), want, atol=1e-5)


def test_spline_matrix_is_the_natural_cubic_spline_by_hand():
    """Knots at steps 0, 2, 4 with values (0, 1, 0): the natural spline on [0, 2] is the odd
    cubic S(x) = a x + b x^3 in x / 2 with S(1) = 1, S'(1) = 0 (symmetry): a = 3/2, b = -1/2, so
    S at step 1 is 0.75 - 0.0625 = 0.6875; a line's knots give the line back."""
    from c2ftp.modules.coarse import spline_matrix
    s = spline_matrix(4, (2, 4))
    assert s.shape == (4, 3)
    assert torch.allclose(s @ torch.tensor([0.0, 1.0, 0.0]), torch.tensor([0.6875, 1.0, 0.6875, 0.0]))
    # uneven knots 0, 1, 3 through (0, 1, 0): M_1 = -1.5 from 6 M_1 = 6 (-1/2 - 1); on [1, 3]
    # S = 1 + t'/2 - 0.75 t'^2 + 0.125 t'^3 (t' = t - 1: S(3) = 0, S''(3) = 0), so S(2) = 0.875
    assert torch.allclose(spline_matrix(3, (1, 3)) @ torch.tensor([0.0, 1.0, 0.0]), torch.tensor([1.0, 0.875, 0.0]))
    s25 = spline_matrix(25, (5, 10, 15, 20, 25))
    knots = torch.tensor([0.0, 5.0, 10.0, 15.0, 20.0, 25.0])
    assert torch.allclose(s25 @ (0.3 * knots - 1.0), 0.3 * torch.arange(1.0, 26.0) - 1.0, atol=1e-5)
    y = torch.tensor([0.0, 2.0, -1.0, 0.5, 3.0, 1.0])
    v = s25 @ y
    assert torch.allclose(v[4::5], y[1:], atol=1e-6)  # through every knot
    full = torch.cat([y[:1], v])  # steps 0 .. 25: second differences continuous, ~0 at both ends
    d2 = full[2:] - 2 * full[1:-1] + full[:-2]
    assert (d2[1:] - d2[:-1]).abs().max() < 0.6 and abs(float(d2[0])) < 0.1 and abs(float(d2[-1])) < 0.1


def test_a_strided_decoder_gives_its_knots_and_a_residual_that_starts_at_zero():
    """dec_knots (2, 5, 10, 15, 20, 25): 6 LSTM steps; the outputs at those steps are dec_out of
    them, and between them the spline through 0 (means) or the first knot (spreads, correlation)."""
    from c2ftp.modules.coarse import CoarseModule, spline_matrix
    from c2ftp.modules.slots import dense_to_slots
    from .test_model import tensors
    torch.manual_seed(5)
    knots = (2, 5, 10, 15, 20, 25)
    c = CoarseModule(replace(EDGE.model, dec_knots=knots)).eval()
    seen = {}
    c.dec_out.register_forward_hook(lambda mod, inp, out: seen.update(knots=out))
    h, nb, m = tensors(2)
    with torch.no_grad():
        ctx = c.context(h, *dense_to_slots(nb, m))
        w = torch.einsum("hfn,mn->mhf", c.U, c.mode_onehots).softmax(dim=1)
        out = c.decode(ctx, w)
    at = seen["knots"].view(6, 6, 2, 5).permute(2, 1, 0, 3)  # [B, M, 6 knots, 5]
    assert out.shape == (2, 6, 25, 5) and seen["knots"].shape[0] == 6 and c.U.shape[1] == 6
    assert torch.allclose(out[:, :, [k - 1 for k in knots]], at, atol=1e-5)
    start = torch.cat([torch.zeros_like(at[:, :, :1, :2]), at[:, :, :1, 2:]], -1)
    want = torch.einsum("fk,bmkc->bmfc", spline_matrix(25, knots), torch.cat([start, at], 2))
    assert torch.allclose(out, want, atol=1e-5)
    assert not torch.allclose(out[:, :, 0, :2], at[:, :, 0, :2], atol=1e-3)  # the means start from 0


def test_knots_that_are_not_increasing_future_steps_ending_at_the_last_are_refused():
    from c2ftp.config import ConfigError
    from c2ftp.modules.coarse import CoarseModule
    for bad in ((5, 10, 20), (0, 25), (10, 5, 25), (5, 5, 25), (5, 26)):
        with pytest.raises(ConfigError, match=r"dec_knots=\[.*\]; expected increasing future steps in 1..25 ending at 25"):
            CoarseModule(replace(EDGE.model, dec_knots=bad))
    with pytest.raises(ConfigError, match="expected integer future steps"):
        CoarseModule(replace(EDGE.model, dec_knots=(2.5, 25)))
