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
    with pytest.raises(ValueError, match="noise 'white'; expected one of"):
        JointObjective(coarse, StubDenoiser(), 4, 3, noise="white")
    with pytest.raises(ValueError, match="placement 'top'; expected one of"):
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
