"""Each stage's training objective (c2ftp/training/objectives.py) on inputs whose loss is
known by hand: stub modules return fixed Gaussians and maneuver probabilities, so the value
of every term -- which mode is the true one, which axis is summed, what is averaged over
what -- is a number computed here, not by the code under test."""
from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest
import torch
from torch import nn

from c2ftp.training.objectives import (CoarseObjective, DenoiserObjective, JointObjective, LateralWeighting,
                                       VlstmObjective, coarse_point_terms, maneuver_ce, pick_mode, true_mode)

B, T, M = 2, 4, 6  # 2 targets, 4 future steps, 3 lateral x 2 longitudinal modes
LOG_2PI = math.log(2 * math.pi)


def probs():
    """p_lat [B, 3], p_lon [B, 2] with known logs; labels lat = (1, 2), lon = (0, 1)."""
    p_lat = torch.tensor([[0.5, 0.25, 0.25], [0.1, 0.1, 0.8]])
    p_lon = torch.tensor([[0.8, 0.2], [0.5, 0.5]])
    return p_lat, p_lon, torch.tensor([1, 2]), torch.tensor([0, 1])


def gaussians(fut, offset=10.0):
    """[B, M, T, 5]: every mode's mean ``offset`` m off along x except the true mode's
    (lat * 2 + lon: modes 2 and 5), whose mean is the truth moved by (0.3, -0.4); sigma 1."""
    g = torch.zeros(B, M, T, 5)
    g[..., 0] = fut[:, None, :, 0] + offset
    g[..., 1] = fut[:, None, :, 1]
    g[..., 2:4] = 1.0
    for b, m in enumerate((2, 5)):
        g[b, m, :, 0] = fut[b, :, 0] + 0.3
        g[b, m, :, 1] = fut[b, :, 1] - 0.4
    return g


class StubCoarse(nn.Module):
    """A coarse module that returns fixed outputs (and counts its calls)."""

    def __init__(self, gauss, p_lat, p_lon):
        super().__init__()
        self.w = nn.Parameter(torch.zeros(()))  # something to train
        self.gauss, self.p_lat, self.p_lon = gauss, p_lat, p_lon
        self.cfg = SimpleNamespace(num_lon=2)

    def forward(self, hist, nbrs, nbrs_mask):
        return self.gauss + self.w, self.p_lat, self.p_lon


def fut_and_inputs():
    fut = torch.arange(B * T * 2, dtype=torch.float32).reshape(B, T, 2) / 4
    return fut, torch.zeros(B, 16, 2), torch.zeros(B, 39, 16, 2), torch.zeros(B, 39, dtype=torch.bool)


def test_true_mode_and_pick_mode_follow_lat_times_num_lon_plus_lon():
    _, _, lat, lon = probs()
    assert true_mode(lat, lon, 2).tolist() == [2, 5]
    g = torch.arange(B * M, dtype=torch.float32).reshape(B, M, 1, 1).expand(B, M, T, 5)
    assert pick_mode(g, torch.tensor([2, 5]))[:, 0, 0].tolist() == [2.0, 11.0]


def test_maneuver_cross_entropy_is_each_heads_nll_of_its_label():
    p_lat, p_lon, lat, lon = probs()
    want = (-math.log(0.25) - math.log(0.8) - math.log(0.8) - math.log(0.5)) / 2
    assert maneuver_ce(p_lat, p_lon, lat, lon).item() == pytest.approx(want, rel=1e-5)


def test_lateral_weighting_focal_and_class_weights_by_hand():
    """gamma 2: weights (1 - p_true)^2 = 0.5625 and 0.04, normalised to mean 1; class weights
    3 and 1 for classes 1 and 2: weights 3 x 0.5625 and 0.04, normalised."""
    p_lat, _, lat, _ = probs()
    nll = np.array([-math.log(0.25), -math.log(0.8)])
    w = np.array([0.75 ** 2, 0.2 ** 2])
    assert LateralWeighting(2.0)(p_lat, lat).item() == pytest.approx(float((w / w.mean() * nll).mean()), rel=1e-5)
    cw = LateralWeighting(2.0, [1.0, 3.0, 1.0])(p_lat, lat).item()
    w2 = w * np.array([3.0, 1.0])
    assert cw == pytest.approx(float((w2 / w2.mean() * nll).mean()), rel=1e-5)
    assert LateralWeighting()(p_lat, lat).item() == pytest.approx(float(nll.mean()), rel=1e-5)


def test_coarse_point_terms_nll_of_the_true_mode_plus_mixture_mean_error():
    fut, *_ = fut_and_inputs()
    p_lat, p_lon, lat, lon = probs()
    g = gaussians(fut)
    coarse = SimpleNamespace(cfg=SimpleNamespace(num_lon=2))
    nll = LOG_2PI + (0.3 ** 2 + 0.4 ** 2) / 2  # sigma 1, rho 0, off by (0.3, -0.4)
    assert coarse_point_terms(coarse, g, p_lat, p_lon, fut, lat, lon, 0.0).item() == pytest.approx(nll, rel=1e-5)
    # mixture mean: the true mode (prob P) off by (0.3, -0.4), the rest (1 - P) off by (10, 0)
    pm = (p_lat[:, :, None] * p_lon[:, None, :]).flatten(1)
    p_true = pm[torch.arange(B), torch.tensor([2, 5])].numpy()
    sq = (0.3 * p_true + 10.0 * (1 - p_true)) ** 2 + (0.4 * p_true) ** 2
    got = coarse_point_terms(coarse, g, p_lat, p_lon, fut, lat, lon, 0.5).item()
    assert got == pytest.approx(nll + 0.5 * float(sq.mean()), rel=1e-5)


def test_coarse_objective_warm_up_is_the_true_modes_squared_error_summed_over_axes():
    fut, hist, nbrs, mask = fut_and_inputs()
    p_lat, p_lon, lat, lon = probs()
    obj = CoarseObjective(StubCoarse(gaussians(fut), p_lat, p_lon))
    ce = maneuver_ce(p_lat, p_lon, lat, lon).item()
    assert obj(hist, fut, nbrs, mask, lat, lon).item() == pytest.approx(0.3 ** 2 + 0.4 ** 2 + ce, rel=1e-5)
    obj.use_mse = False  # after the warm-up: the NLL of the true mode
    nll = LOG_2PI + (0.3 ** 2 + 0.4 ** 2) / 2
    assert obj(hist, fut, nbrs, mask, lat, lon).item() == pytest.approx(nll + ce, rel=1e-5)


def test_coarse_objective_uses_its_lateral_weighting():
    fut, hist, nbrs, mask = fut_and_inputs()
    p_lat, p_lon, lat, lon = probs()
    plain = CoarseObjective(StubCoarse(gaussians(fut), p_lat, p_lon))(hist, fut, nbrs, mask, lat, lon).item()
    lw = LateralWeighting(2.0)
    focal = CoarseObjective(StubCoarse(gaussians(fut), p_lat, p_lon), lat_weighting=lw)(hist, fut, nbrs, mask, lat, lon)
    want = plain - LateralWeighting()(p_lat, lat).item() + lw(p_lat, lat).item()
    assert focal.item() == pytest.approx(want, rel=1e-5) and abs(focal.item() - plain) > 1e-3


class StubDenoiser(nn.Module):
    def __init__(self):
        super().__init__()
        self.calls = []

    def context(self, hist, nbrs, nbrs_mask):
        return hist.sum() * 0 + 7.0

    def noise_loss(self, fut, chi, draws):
        self.calls.append((fut, float(chi), draws))
        return torch.tensor(1.5)


def test_denoiser_objective_is_the_noise_loss_on_the_future_with_its_draws():
    fut, hist, nbrs, mask = fut_and_inputs()
    d = StubDenoiser()
    _, _, lat, lon = probs()
    assert DenoiserObjective(d, draws=3)(hist, fut, nbrs, mask, lat, lon).item() == 1.5
    (f, chi, draws), = d.calls
    assert torch.equal(f, fut) and chi == 7.0 and draws == 3


def test_vlstm_objective_is_the_squared_error_summed_over_axes_averaged_over_steps():
    fut, hist, nbrs, mask = fut_and_inputs()
    _, _, lat, lon = probs()
    model = lambda h: fut + torch.tensor([0.3, -0.4])  # noqa: E731
    assert VlstmObjective(model)(hist, fut, nbrs, mask, lat, lon).item() == pytest.approx(0.25, rel=1e-5)


def test_joint_objective_refuses_unknown_noise_and_placement():
    fut, *_ = fut_and_inputs()
    p_lat, p_lon, _, _ = probs()
    coarse = StubCoarse(gaussians(fut), p_lat, p_lon)
    with pytest.raises(ValueError, match="noise='white'; expected one of"):
        JointObjective(coarse, StubDenoiser(), 4, 3, noise="white")
    with pytest.raises(ValueError, match="placement='top'; expected one of"):
        JointObjective(coarse, StubDenoiser(), 4, 3, placement="top")


def trainable(obj):
    return {id(p) for p in obj.parameters() if p.requires_grad}


def test_joint_trains_the_coarse_module_only_and_refine_the_denoiser_only():
    from c2ftp.config import EDGE
    from c2ftp.modules.coarse import CoarseModule
    from c2ftp.modules.denoiser import Denoiser
    from c2ftp.training.objectives import RefineObjective
    coarse, den = CoarseModule(EDGE.model), Denoiser(EDGE.model)
    joint = JointObjective(coarse, den, 4, 2)
    assert trainable(joint) == {id(p) for p in coarse.parameters()}
    coarse, den = CoarseModule(EDGE.model), Denoiser(EDGE.model)
    refine = RefineObjective(coarse, den, 4, (3,), "by_probability", "latin_hypercube")
    assert trainable(refine) == {id(p) for p in den.parameters()}
    refine.train()
    assert not coarse.training and den.training  # the frozen coarse module stays in eval mode


def test_jerk_is_the_mean_third_difference_per_trajectory():
    t = torch.arange(25, dtype=torch.float32)
    traj = torch.zeros(2, 3, 25, 2)
    traj[1, 2, :, 1] = 0.01 * t ** 3  # third difference 0.06 at every step
    traj[0, 1, :, 0] = 0.5 * t  # straight: no jerk
    from c2ftp.training.objectives import jerk
    j = jerk(traj)
    assert j.shape == (2, 3) and float(j[1, 2]) == pytest.approx(0.06, rel=1e-4) and float(j.sum() - j[1, 2]) == 0.0


def test_stratify_one_group_puts_the_k_draws_on_the_stratum_midpoints_by_rank():
    from c2ftp.training.objectives import stratify_one_group
    from c2ftp_runtime.sampling import stratum_table
    z = torch.tensor([[[[0.3, -1.0]], [[-2.0, 0.5]], [[1.1, 0.0]]]])  # [1, K=3, 1, 2]
    q = torch.from_numpy(stratum_table(3)[3])  # the 3 midpoints, ascending
    got = stratify_one_group(z)
    assert got.shape == z.shape and got.dtype == z.dtype
    assert got[0, :, 0, 0].tolist() == [q[1].item(), q[0].item(), q[2].item()]  # ranks 1, 0, 2 on x
    assert got[0, :, 0, 1].tolist() == [q[0].item(), q[2].item(), q[1].item()]  # ranks 0, 2, 1 on y


def test_wta_winner_is_the_head_of_least_ade_per_target():
    from c2ftp.training.objectives import WtaObjective
    fut = torch.zeros(2, 25, 2)
    traj = torch.ones(2, 3, 25, 2)
    traj[0, 2] = 0.1
    traj[1, 0] = -0.2
    ade, best = WtaObjective.winner(traj, fut)
    assert ade.shape == (2, 3) and best.tolist() == [2, 0]
    assert float(ade[0, 2]) == pytest.approx(0.1 * 2 ** 0.5, rel=1e-5)


class StubSampler(nn.Module):
    """A coarse module (for RefineObjective) whose Gaussians put every sample on one track,
    and a denoiser whose refinement returns ``pred`` whatever it is given (recording tau)."""

    def __init__(self, pred):
        super().__init__()
        self.w = nn.Parameter(torch.zeros(()))
        self.pred, self.taus = pred, []

    def forward(self, hist, nbrs, nbrs_mask):
        b = hist.shape[0]
        g = torch.zeros(b, 6, 25, 5)
        g[..., 2:4] = 1.0
        return g, torch.full((b, 3), 1 / 3), torch.full((b, 2), 0.5)

    def context(self, hist, nbrs, nbrs_mask):
        return torch.zeros(hist.shape[0], 4) + self.w

    def refine(self, samples, chi, tau):
        self.taus.append(tau)
        return self.pred + 0 * chi.sum()


def test_refine_objective_sums_its_terms_with_their_weights_and_cycles_tau():
    from c2ftp.training.objectives import RefineObjective, jerk
    fut = torch.zeros(2, 25, 2)
    pred = torch.zeros(2, 3, 25, 2)
    pred[:, 0, :, 0] = 1.0  # 1 m off everywhere
    pred[:, 1, :, 1] = 2.0 + 0.01 * torch.arange(25, dtype=torch.float32) ** 3  # rough, far
    pred[:, 2, -1, 0] = 4.0  # on the truth but for the last step: ADE 0.16, FDE 4
    den = StubSampler(pred)
    obj = RefineObjective(StubSampler(pred), den, 3, (3, 10), "by_probability", "latin_hypercube",
                          fde_weight=2.0, sample_weight=0.5, jerk_weight=3.0, seed=2)
    hist, nbrs, mask = torch.zeros(2, 16, 2), torch.zeros(2, 39, 16, 2), torch.zeros(2, 39, dtype=torch.bool)
    lat = lon = torch.zeros(2, dtype=torch.long)
    err = (pred - fut[:, None]).norm(dim=-1)
    ade, fde = err.mean(-1), err[..., -1]
    want = (ade.min(1).values.mean() + 2.0 * fde.min(1).values.mean() + 0.5 * ade.mean()
            + 3.0 * jerk(pred).mean())
    assert float(obj(hist, fut, nbrs, mask, lat, lon).detach()) == pytest.approx(float(want), rel=1e-6)
    seeds = []
    obj.coarse_samples = lambda h, n, m, seed: (seeds.append(seed), torch.zeros(2, 3, 25, 2))[1]
    obj(hist, fut, nbrs, mask, lat, lon)
    obj(hist, fut, nbrs, mask, lat, lon)
    assert den.taus == [3, 10, 3] and seeds == [2 * 1_000_003 + 1, 2 * 1_000_003 + 2]
    plain = RefineObjective(StubSampler(pred), StubSampler(pred), 3, (3,), "by_probability", "latin_hypercube")
    assert (plain.fde_weight, plain.sample_weight, plain.jerk_weight, plain.seed, plain.calls) == (1.0, 0.1, 1.0, 0, 0)


def test_refine_objective_near_term_is_the_min_of_k_ade_over_the_first_second():
    """The near term picks its own best sample over the first 5 steps (1 s at 5 Hz): here
    not the ADE winner, and a different value over 4 or 6 steps."""
    from c2ftp.training.objectives import NEAR_STEPS, RefineObjective
    fut = torch.zeros(1, 25, 2)
    pred = torch.zeros(1, 2, 25, 2)
    pred[0, 0, :5, 0] = 1.0  # 1 m off in the first second, on the truth after: ADE 0.2
    pred[0, 1, :4, 1] = 0.5  # 0.5 m off for 4 steps, 0.1 m at step 5, 3 m after: ADE 2.5
    pred[0, 1, 4, 1] = 0.1
    pred[0, 1, 5:, 1] = 3.0
    obj = RefineObjective(StubSampler(pred), StubSampler(pred), 2, (3,), "by_probability", "latin_hypercube",
                          near_weight=2.0)
    t = obj.losses(pred, fut)
    assert NEAR_STEPS == 5
    assert float(t["min_ade_near"]) == pytest.approx(2.1 / 5, rel=1e-6)  # 4 steps: 0.5, 6 steps: 5/6
    assert float(t["min_ade"]) == pytest.approx(0.2, rel=1e-6)
    plain = RefineObjective(StubSampler(pred), StubSampler(pred), 2, (3,), "by_probability", "latin_hypercube")
    assert plain.near_weight == 0.0
    assert float(obj.total(t) - plain.total(t)) == pytest.approx(2.0 * 2.1 / 5, rel=1e-5)
    hist, nbrs, mask = torch.zeros(1, 16, 2), torch.zeros(1, 39, 16, 2), torch.zeros(1, 39, dtype=torch.bool)
    lat = lon = torch.zeros(1, dtype=torch.long)
    assert float(obj(hist, fut, nbrs, mask, lat, lon).detach()) == pytest.approx(float(obj.total(t)), rel=1e-6)


def test_refine_objective_scores_the_blended_samples_the_runtime_returns():
    """With a blend w per future step the loss sees coarse + w (refined - coarse): coarse samples
    all zero, the refinement 1 m to the right everywhere, truth 0.5 m to the right; w = 0 up to
    step 10, a ramp to 1 at step 25 (c2ftp.evaluation.blend.ramp(10, 25, 1.0)): the output is
    max(0, (t - 10) / 15) m, so ADE = mean_t |0.5 - w_t| and FDE = 0.5 (w = 1 at the end) --
    the plain loop's ADE and FDE would be 0.5 and 0.5."""
    from c2ftp.evaluation.blend import ramp
    from c2ftp.training.objectives import RefineObjective
    fut = torch.zeros(1, 25, 2)
    fut[..., 0] = 0.5
    refined = torch.zeros(1, 1, 25, 2)
    refined[..., 0] = 1.0
    w = ramp(10, 25, 1.0)
    obj = RefineObjective(StubSampler(refined), StubSampler(refined), 1, (3,), "by_probability", "latin_hypercube",
                          sample_weight=0.0, jerk_weight=0.0, fde_weight=0.0, blend=w)
    obj.coarse_samples = lambda h, n, m, seed: torch.zeros(1, 1, 25, 2)
    hist, nbrs, mask = torch.zeros(1, 16, 2), torch.zeros(1, 39, 16, 2), torch.zeros(1, 39, dtype=torch.bool)
    lat = lon = torch.zeros(1, dtype=torch.long)
    want = float(np.abs(0.5 - w).mean())
    assert float(obj(hist, fut, nbrs, mask, lat, lon).detach()) == pytest.approx(want, rel=1e-6)
    assert want != pytest.approx(0.5)
    t = obj.losses(obj.output(torch.zeros(1, 1, 25, 2), refined), fut)
    assert float(t["min_fde"]) == pytest.approx(0.5, rel=1e-6)
    plain = RefineObjective(StubSampler(refined), StubSampler(refined), 1, (3,), "by_probability", "latin_hypercube")
    assert plain.blend is None and torch.equal(plain.output(torch.zeros(1, 1, 25, 2), refined), refined)


def test_refine_objective_coarse_samples_are_the_runtimes_draws():
    from c2ftp.training.objectives import RefineObjective
    from c2ftp_runtime.sampling import draw_samples
    coarse = StubSampler(None)
    obj = RefineObjective(coarse, StubSampler(None), 4, (3,), "by_probability", "latin_hypercube")
    hist, nbrs, mask = torch.zeros(2, 16, 2), torch.zeros(2, 39, 16, 2), torch.zeros(2, 39, dtype=torch.bool)
    got = obj.coarse_samples(hist, nbrs, mask, seed=11)
    g, pl, po = coarse(hist, nbrs, mask)
    want = draw_samples(g.numpy(), (pl[:, :, None] * po[:, None, :]).flatten(1).numpy(), 4, "by_probability",
                        "latin_hypercube", 11)
    assert got.dtype == torch.float32 and np.array_equal(got.numpy(), want)


def test_joint_horizon_steps_are_the_reported_seconds():
    from c2ftp.config import EDGE
    from c2ftp.modules.coarse import CoarseModule
    from c2ftp.modules.denoiser import Denoiser
    obj = JointObjective(CoarseModule(EDGE.model), Denoiser(EDGE.model), 4, 2)
    assert obj.horizon_steps == [4, 9, 14, 19, 24]  # 1, 2, .. 5 s at 5 Hz (0-based steps)
    assert (obj.coarse_weight, obj.mse_weight, obj.jerk_weight, obj.noise, obj.placement) == \
        (0.0, 0.0, 0.0, "independent", "true_mode")


class JointCoarse(StubCoarse):
    """StubCoarse with the pieces JointObjective reads (spec, constant velocity)."""

    def __init__(self, gauss, p_lat, p_lon):
        super().__init__(gauss, p_lat, p_lon)
        self.spec = SimpleNamespace(dt_s=0.2, num_fut_steps=T)

    def constant_velocity(self, hist):
        return torch.zeros(hist.shape[0], self.spec.num_fut_steps, 2)


class Identity(nn.Module):
    def context(self, hist, nbrs, nbrs_mask):
        return torch.zeros(hist.shape[0], 1)

    def refine(self, samples, chi, steps):
        return samples


@pytest.mark.parametrize("placement", ["true_mode", "by_probability"])
def test_joint_objective_min_of_k_of_the_placed_samples_plus_cross_entropy(placement):
    """Sigmas of 1e-6: every sample sits on its mode's mean. The true modes (2, 5) are 0.5 m off
    the truth, the others 10 m; the most probable mode is not the true one, so placing by the
    argmax would give 10. min-of-K = 0.5 either way the samples are placed (by probability the
    true mode gets samples too), and the maneuver cross-entropy adds on."""
    fut, hist, nbrs, mask = fut_and_inputs()
    p_lat, p_lon, lat, lon = probs()
    g = gaussians(fut)
    g[..., 2:4] = 1e-6
    obj = JointObjective(JointCoarse(g, p_lat, p_lon), Identity(), 20, 1, placement=placement)
    ce = maneuver_ce(p_lat, p_lon, lat, lon).item()
    assert float(obj(hist, fut, nbrs, mask, lat, lon).detach()) == pytest.approx(0.5 + ce, rel=1e-4)
    lw = LateralWeighting(2.0)
    obj = JointObjective(JointCoarse(g, p_lat, p_lon), Identity(), 20, 1, placement=placement, lat_weighting=lw)
    want = 0.5 + ce - LateralWeighting()(p_lat, lat).item() + lw(p_lat, lat).item()
    assert float(obj(hist, fut, nbrs, mask, lat, lon).detach()) == pytest.approx(want, rel=1e-4)


@pytest.mark.parametrize("placement", ["true_mode", "by_probability"])
def test_joint_objective_extra_terms_by_hand(placement):
    """coarse_weight x the true mode's NLL (sigma 1: log 2 pi + 0.125); mse_weight x the
    mixture mean's squared error relative to constant velocity's (zero) at the 1 s, 2 s steps
    of a 10-step future (steps 4 and 9), the modes' errors growing with time."""
    t2 = 10
    fut = torch.arange(B * t2 * 2, dtype=torch.float32).reshape(B, t2, 2) / 4
    hist, nbrs, mask = torch.zeros(B, 16, 2), torch.zeros(B, 39, 16, 2), torch.zeros(B, 39, dtype=torch.bool)
    p_lat, p_lon, lat, lon = probs()
    g = torch.zeros(B, M, t2, 5)
    g[..., :2] = fut[:, None]
    g[..., 0] += 0.1 * torch.arange(1, t2 + 1, dtype=torch.float32) * torch.arange(M, dtype=torch.float32)[:, None]
    g[..., 2:4] = 1.0
    coarse = JointCoarse(g, p_lat, p_lon)
    coarse.spec = SimpleNamespace(dt_s=0.2, num_fut_steps=t2)

    def run(**kw):
        torch.manual_seed(0)
        return float(JointObjective(coarse, Identity(), 20, 1, placement=placement, **kw)(hist, fut, nbrs, mask, lat, lon).detach())
    plain = run()
    true_off = 0.1 * torch.arange(1, t2 + 1, dtype=torch.float32)[None] * torch.tensor([2.0, 5.0])[:, None]  # [B, T]
    nll = float((LOG_2PI + true_off ** 2 / 2).mean())
    assert run(coarse_weight=2.0) - plain == pytest.approx(2.0 * nll, rel=1e-4)
    pm = (p_lat[:, :, None] * p_lon[:, None, :]).flatten(1)
    mean = (pm[:, :, None, None] * g[..., :2]).sum(1)
    num = ((mean - fut) ** 2).sum(-1).sum(0)
    den = (fut ** 2).sum(-1).sum(0)  # constant velocity here: zero
    assert run(mse_weight=0.5) - plain == pytest.approx(0.5 * float((num / den)[[4, 9]].mean()), rel=1e-4)


def test_a_label_of_probability_zero_costs_log_1e9_not_nan():
    p_lat = torch.tensor([[1.0, 0.0, 0.0]])
    p_lon = torch.tensor([[1.0, 0.0]])
    got = maneuver_ce(p_lat, p_lon, torch.tensor([2]), torch.tensor([1])).item()
    assert got == pytest.approx(-2 * math.log(1e-9), rel=1e-3)
    assert LateralWeighting(2.0)(p_lat, torch.tensor([1])).item() == pytest.approx(-math.log(1e-9), rel=1e-3)


def test_coarse_objective_after_the_warm_up_adds_the_mixture_mean_term():
    fut, hist, nbrs, mask = fut_and_inputs()
    p_lat, p_lon, lat, lon = probs()
    g = gaussians(fut)
    obj = CoarseObjective(StubCoarse(g, p_lat, p_lon), mse_weight=0.5)
    obj.use_mse = False
    want = coarse_point_terms(SimpleNamespace(cfg=SimpleNamespace(num_lon=2)), g, p_lat, p_lon, fut, lat, lon, 0.5).item()
    assert obj(hist, fut, nbrs, mask, lat, lon).item() == pytest.approx(want + maneuver_ce(p_lat, p_lon, lat, lon).item(),
                                                                          rel=1e-5)
    from c2ftp.training.objectives import WtaObjective
    assert WtaObjective(None).ce_weight == 1.0


@pytest.mark.parametrize("noise", ["latin_hypercube", "independent"])
def test_joint_samples_of_the_true_mode_take_the_stratum_midpoints_with_latin_hypercube(noise):
    from c2ftp_runtime.sampling import stratum_table
    fut, hist, nbrs, mask = fut_and_inputs()
    p_lat, p_lon, lat, lon = probs()
    g = gaussians(fut)  # sigma 1, rho 0: a sample's offset from its mode's mean is its draw
    obj = JointObjective(JointCoarse(g, p_lat, p_lon), Identity(), 5, 1, noise=noise)
    out = []
    torch.manual_seed(3)
    obj.refined(hist, nbrs, mask, true_mode(lat, lon, 2), samples_out=out)
    z = out[0][0, :, 0, 0] - g[0, 2, 0, 0]  # target 0 (true mode 2), step 0, x: [K]
    mid = torch.from_numpy(stratum_table(5)[5])
    stratified = torch.allclose(torch.sort(z).values, mid, atol=1e-5)
    assert stratified == (noise == "latin_hypercube")
    assert torch.allclose(out[0][0, :, 0, 0], out[0][0, :, -1, 0] - (g[0, 2, -1, 0] - g[0, 2, 0, 0]), atol=1e-5)
