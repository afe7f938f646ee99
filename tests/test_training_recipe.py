"""The final training recipe's pieces: the mixture mean (runtime and loss), the cosine
schedule, early stopping, the train-config checks, and the smoothed lanelet headings."""
from __future__ import annotations

import math
from statistics import NormalDist

import numpy as np
import pytest
import torch

from c2ftp.config import ConfigError, TrainConfig, check_train_config
from c2ftp.data.commonroad import _centre_tangents, _nearest_on
from c2ftp.losses.gaussian import mean_error_vs_cv, mixture_mean_sq_error
from c2ftp.training.loop import COSINE_FLOOR, epochs_since_best, fit, make_scheduler
from c2ftp_runtime.predictor import Prediction


def _prediction(probs, means):
    b, m = probs.shape
    coarse = np.zeros((b, m, 25, 5), np.float32)
    coarse[..., :2] = means
    coarse[..., 2:4] = 1.0
    return Prediction(trajectories=np.zeros((b, 1, 25, 2), np.float32), mode_probs=probs.astype(np.float32),
                      coarse=coarse, mode=probs.argmax(1), coarse_samples=np.zeros((b, 1, 25, 2), np.float32))


def test_coarse_mean_is_the_probability_weighted_mean_and_mode_mean_the_argmax():
    probs = np.array([[0.1, 0.6, 0.0, 0.0, 0.3, 0.0]])
    means = np.zeros((1, 6, 25, 2), np.float32)
    means[0, 1, :, 1] = 10.0  # mode 1 along travel 10 m
    means[0, 4, :, 0] = -3.5  # mode 4 one lane to the left, 0 m ahead
    means[0, 0, :, 1] = 20.0
    p = _prediction(probs, means)
    # by hand: x = 0.3 * -3.5 = -1.05, y = 0.1 * 20 + 0.6 * 10 = 8.0
    np.testing.assert_allclose(p.coarse_mean[0, 7], [-1.05, 8.0], rtol=1e-6)
    np.testing.assert_array_equal(p.mode_mean[0, 7], [0.0, 10.0])
    assert p.coarse_mean.shape == (1, 25, 2) and p.coarse_mean.dtype == np.float32


def test_mixture_mean_squared_error_by_hand():
    gauss = torch.zeros(1, 2, 3, 5)
    gauss[0, 0, :, 1] = 4.0  # mode 0: 4 m ahead
    gauss[0, 1, :, 0] = 2.0  # mode 1: 2 m left
    probs = torch.tensor([[0.25, 0.75]])
    fut = torch.zeros(1, 3, 2)
    fut[..., 1] = 3.0
    # mixture mean (1.5, 1.0); error (1.5, -2.0): 1.5^2 + 2^2 = 6.25 m^2 per step
    assert float(mixture_mean_sq_error(gauss, probs, fut)) == pytest.approx(6.25)


def test_mean_error_relative_to_constant_velocity_by_hand():
    fut = torch.zeros(2, 3, 2)
    gauss = torch.zeros(2, 1, 3, 5)
    gauss[:, 0, :, 0] = torch.tensor([1.0, 1.0, 3.0])  # the mean 1, 1, 3 m off by step
    cv = torch.zeros(2, 3, 2)
    cv[..., 1] = torch.tensor([2.0, 1.0, 3.0])  # constant velocity 2, 1, 3 m off
    # per step 1/4, 1/1, 9/9 -> mean 0.75: each horizon counts alike, not by its m^2
    got = mean_error_vs_cv(gauss, torch.ones(2, 1), fut, cv)
    assert float(got) == pytest.approx(0.75)
    # only the steps asked for: steps 0 and 2 -> (1/4 + 9/9) / 2
    assert float(mean_error_vs_cv(gauss, torch.ones(2, 1), fut, cv, steps=[0, 2])) == pytest.approx(0.625)


def rates(kind, lr, epochs, decay_every, decay, n=5):
    """The learning rate of each of the first n epochs under make_scheduler's schedule."""
    opt = torch.optim.SGD([torch.nn.Parameter(torch.zeros(1))], lr=lr)
    sched = make_scheduler(opt, kind, epochs=epochs, decay_every=decay_every, decay=decay)
    lrs = []
    for _ in range(n):
        lrs.append(opt.param_groups[0]["lr"])
        opt.step()
        sched.step()
    return lrs, sched


def test_step_schedule_decays_every_n_epochs():
    assert rates("step", 1.0, 9, 2, 0.5)[0] == [1.0, 1.0, 0.5, 0.5, 0.25]
    assert rates("step", 1.0, 9, 0, 0.5, n=1)[1].step_size == 1  # decay_every 0: every epoch


def test_cosine_schedule_runs_from_the_rate_to_the_floor():
    lrs, _ = rates("cosine", 1e-3, 5, 10, 0.5)
    opt = torch.optim.SGD([torch.nn.Parameter(torch.zeros(1))], lr=1e-3)
    assert lrs[0] == pytest.approx(1e-3) and lrs[-1] == pytest.approx(COSINE_FLOOR * 1e-3)
    mid = COSINE_FLOOR * 1e-3 + (1e-3 - COSINE_FLOOR * 1e-3) * 0.5 * (1 + math.cos(math.pi * 2 / 4))
    assert lrs[2] == pytest.approx(mid)
    assert all(a > b for a, b in zip(lrs, lrs[1:]))
    with pytest.raises(ValueError, match="cosine"):
        make_scheduler(opt, "linear", 5, 10, 0.5)


def test_epochs_since_best_counts_from_the_selectable_epochs():
    rows = [{"val_metric": v} for v in (0.1, 5.0, 3.0, 4.0, 3.5)]
    assert epochs_since_best(rows, 0) == 4  # epoch 1 (0.1) is the best
    assert epochs_since_best(rows, 1) == 2  # warm-up epoch not selectable: best is 3.0
    assert epochs_since_best(rows[:1], 1) == 0


class _Quadratic(torch.nn.Module):
    def __init__(self):
        super().__init__()
        self.w = torch.nn.Parameter(torch.zeros(1))

    def forward(self, *tensors):
        return ((self.w - 1.0) ** 2).sum()


class _Tiny:
    """The few Batch methods ``fit`` uses."""

    def __len__(self):
        return 8

    def index(self, idx):
        return self

    def to(self, device):
        return self

    def tensors(self):
        return ()


def test_early_stopping_stops_after_patience_epochs_without_improvement(tmp_path):
    model = _Quadratic()
    vals = iter([3.0, 2.0, 2.5, 2.4, 2.6, 1.0, 0.5])
    kw = dict(stage="vlstm", objective=model, model=model, model_kind="vlstm", train=_Tiny(),
              validate=lambda m: next(vals), epochs=7, lr=0.1, batch_size=8, samples_per_epoch=0,
              decay_every=10, decay=0.5, grad_clip=0.0, weight_decay=0.0, run_dir=tmp_path, payload={},
              seed=0, device="cpu", resume=False, quiet=True)
    rows = fit(patience=3, **kw)
    # best 2.0 at epoch 2, then 3 epochs without a better one -> stops before epoch 6
    assert [r["val_metric"] for r in rows] == [3.0, 2.0, 2.5, 2.4, 2.6]
    vals = iter([3.0, 2.0, 2.5, 2.4, 2.6, 1.0, 0.5])
    assert len(fit(patience=0, **dict(kw, run_dir=tmp_path / "b"))) == 7


@pytest.mark.parametrize("field,value,match", [("lr_schedule", "linear", "expected one of"),
                                               ("early_stop_patience", -1, ">= 0"),
                                               ("coarse_mse_weight", -0.5, ">= 0"),
                                               ("joint_mse_weight", -0.1, ">= 0"),
                                               ("joint_coarse_weight", -1.0, ">= 0"),
                                               ("joint_jerk_weight", -1.0, ">= 0"),
                                               ("joint_near_weight", -1.0, ">= 0"),
                                               ("joint_placement", "top_mode", "expected one of"),
                                               ("aug_mirror_p", 1.5, "probability"),
                                               ("aug_truncate_p", -0.1, "probability"),
                                               ("aug_speed_range", 1.0, "0 <= r < 1"),
                                               ("lat_focal_gamma", -2.0, ">= 0"),
                                               ("lat_balance", -1.0, ">= 0")])
def test_train_config_checks_name_the_bad_value(field, value, match):
    check_train_config(TrainConfig())
    with pytest.raises(ConfigError, match=match) as e:
        check_train_config(TrainConfig.from_flat({field: value}))
    assert str(value) in str(e.value)


def _lanelet(centre, half_width=1.8):
    """Left / right bounds of a lanelet around a centre polyline (normals by differences)."""
    d = np.gradient(centre, axis=0)
    n = np.stack([-d[:, 1], d[:, 0]], 1) / np.linalg.norm(d, axis=1, keepdims=True)
    return {"left": centre + half_width * n, "right": centre - half_width * n}


def test_lane_heading_on_an_arc_is_the_tangent():
    radius, ang = 80.0, np.linspace(0.0, 1.2, 40)  # 2.5 m segments, counter-clockwise
    ll = _lanelet(np.stack([radius * np.cos(ang), radius * np.sin(ang)], 1))
    starts, dirs, lengths = _centre_tangents(ll)
    a = np.array([0.3, 0.6, 0.9])  # vehicles on the centre line, away from the ends
    dist, d = _nearest_on(radius * np.cos(a), radius * np.sin(a), starts, dirs, lengths)
    tangent = np.stack([-np.sin(a), np.cos(a)], 1)
    err = np.degrees(np.arccos(np.clip((d * tangent).sum(1), -1, 1)))
    assert np.all(dist < 0.01) and np.all(err < 0.05)


def test_lane_heading_averages_out_a_jittered_straight_centre_line():
    x = np.arange(0.0, 200.0, 2.0)
    y = np.where(np.arange(x.size) % 2 == 0, 0.0, 0.1)  # +-0.1 m zig-zag: segments off by 2.9 deg
    ll = {"left": np.stack([x, y + 1.8], 1), "right": np.stack([x, y - 1.8], 1)}
    starts, dirs, lengths = _centre_tangents(ll)
    px = np.array([51.0, 101.0, 149.0])
    _, d = _nearest_on(px, np.zeros(3), starts, dirs, lengths)
    _, seg = _nearest_on(px, np.zeros(3), starts, dirs, lengths, window_m=1e-6)
    # the chord's ends differ by at most the jitter: atan(0.1 / 30) = 0.19 deg
    assert np.all(np.degrees(np.abs(np.arctan2(d[:, 1], d[:, 0]))) < 0.2)
    assert np.all(np.degrees(np.abs(np.arctan2(seg[:, 1], seg[:, 0]))) > 2.5)  # one segment's direction


def test_report_mixture_rmse_is_zero_when_the_modes_average_to_the_truth():
    from c2ftp.evaluation.report import build_report, summary_ok
    n = 3
    t = np.arange(1, 26) * 0.2
    fut = np.stack([np.zeros((n, 25)), np.broadcast_to(25.0 * t, (n, 25))], -1)
    hist = np.stack([np.zeros((n, 16)), 25.0 * (np.arange(-15, 1) * 0.2)[None].repeat(n, 0)], -1)
    gauss = np.zeros((n, 6, 25, 5))
    gauss[..., 2:4] = 1.0
    gauss[:, 0, :, :2] = fut + np.array([0.0, 2.0])  # 2 m ahead of the truth, p = 0.5
    gauss[:, 1, :, :2] = fut - np.array([0.0, 2.0])  # 2 m behind, p = 0.5
    probs = np.zeros((n, 6))
    probs[:, :2] = 0.5
    mode_mean = gauss[:, 0, :, :2]  # argmax ties to mode 0
    samples = np.repeat(fut[:, None], 2, axis=1)
    rep = build_report(fut, samples, samples + 0.1, mode_mean, hist, steps=3, k=2, coarse=(gauss, probs))
    assert rep["models"]["c2ftp_coarse"]["rmse_mixture"] == pytest.approx([0.0] * 5, abs=1e-12)
    assert rep["models"]["c2ftp_coarse"]["rmse"] == pytest.approx([2.0] * 5)
    ok = summary_ok(rep)
    assert ok["coarse_mixture_rmse_at_most_cv_every_horizon"] and ok["c2ftp_below_coarse_every_horizon"]
    rep["models"]["c2ftp"]["minADE"][0] = 1.0  # worse than the coarse samples at 1 s only
    assert not summary_ok(rep)["c2ftp_below_coarse_every_horizon"]


def test_joint_by_probability_samples_the_runtimes_modes_and_trains_them():
    """placement "by_probability": each of the K samples comes from the mode the runtime
    would draw it from (sample_modes on the predicted probabilities), and the min-of-K loss
    reaches the Gaussians it sampled (gradients on their means)."""
    from c2ftp.config import EDGE
    from c2ftp.modules.coarse import CoarseModule
    from c2ftp.modules.denoiser import Denoiser
    from c2ftp.training.objectives import JointObjective
    from c2ftp_runtime.sampling import sample_modes
    torch.manual_seed(0)
    coarse, den = CoarseModule(EDGE.model), Denoiser(EDGE.model)
    obj = JointObjective(coarse, den, k=20, steps=2, noise="latin_hypercube", placement="by_probability")
    b = 3
    mu = torch.zeros(b, 6, 25, 5)
    mu[..., 0] = torch.arange(6.0)[None, :, None] * 10.0  # mode m's mean at x = 10 m
    mu[..., 2:4] = 1e-3
    gauss = mu.clone().requires_grad_(True)
    probs = torch.tensor([[0.7, 0.3, 0, 0, 0, 0], [0.1, 0, 0, 0, 0.9, 0], [0, 0, 0.5, 0, 0, 0.5]])
    x = obj.runtime_samples(gauss, probs)
    want = sample_modes(probs.numpy(), 20, "by_probability")
    np.testing.assert_allclose(x[..., 0, 0].detach().numpy(), 10.0 * want, atol=0.01)
    # Latin hypercube within each mode's group: sigma_x = 1 m, so target 0's 14 samples of
    # mode 0 sit at the 14 stratum midpoints Phi^-1((r + 0.5) / 14) (sigma 1e-3 above: set here)
    g1 = mu.clone()
    g1[..., 2:4] = 1.0
    x1 = obj.runtime_samples(g1, probs)
    got = np.sort(x1[0, want[0] == 0, 0, 0].numpy())
    mid = np.array([NormalDist().inv_cdf((r + 0.5) / 14) for r in range(14)])
    np.testing.assert_allclose(got, mid, atol=1e-4)
    x[:, 0].sum().backward()
    assert gauss.grad[np.arange(b), want[:, 0], :, 0].abs().min() > 0  # sample 0's own mode
    with pytest.raises(ValueError, match="placement"):
        JointObjective(coarse, den, 20, 2, placement="top_mode")


def joint_term(gauss, placement, **weight):
    """The JointObjective's loss with ``weight`` (one of its term weights) minus without it, on
    4 targets whose coarse module returns ``gauss`` [4, 6, 25, 5] (the same draws for both)."""
    from c2ftp.config import EDGE
    from c2ftp.modules.coarse import CoarseModule
    from c2ftp.modules.denoiser import Denoiser
    from c2ftp.training.objectives import JointObjective
    torch.manual_seed(0)
    coarse, den = CoarseModule(EDGE.model), Denoiser(EDGE.model)
    b, t = gauss.shape[0], gauss.shape[2]
    p_lat = torch.tensor([[0.6, 0.3, 0.1]]).repeat(b, 1)
    p_lon = torch.tensor([[0.8, 0.2]]).repeat(b, 1)
    coarse.forward = lambda hist, nbrs, mask: (gauss, p_lat, p_lon)
    hist, fut = torch.zeros(b, 16, 2), torch.zeros(b, t, 2)
    nbrs, mask = torch.zeros(b, 39, 16, 2), torch.zeros(b, 39, dtype=torch.bool)
    lat, lon = torch.zeros(b, dtype=torch.long), torch.zeros(b, dtype=torch.long)
    losses = []
    for w in (False, True):
        torch.manual_seed(1)  # the same draws for both
        obj = JointObjective(coarse, den, k=5, steps=2, placement=placement, **(weight if w else {}))
        losses.append(obj(hist, fut, nbrs, mask, lat, lon))
    return losses[1] - losses[0]


@pytest.mark.parametrize("placement", ["true_mode", "by_probability"])
def test_joint_near_term_is_the_coarse_samples_first_second_min_of_k(placement):
    """joint_near_weight w adds w x the min-of-K ADE of the coarse samples over the first
    second: every mode's mean 0.3 m beside the truth over the first 5 steps and 5 m after,
    sigmas of 1 um, so the term is 0.3 w (the later steps do not enter it, nor its gradient)."""
    gauss = torch.zeros(4, 6, 25, 5)
    gauss[..., :5, 0] = 0.3
    gauss[..., 5:, 0] = 5.0
    gauss[..., 2:4] = 1e-6
    gauss.requires_grad_(True)
    diff = joint_term(gauss, placement, near_weight=2.0)
    assert float(diff.detach()) == pytest.approx(2 * 0.3, rel=1e-3)
    diff.backward()  # the term trains the coarse means of the first second, not the later ones
    assert gauss.grad[..., :5, 0].abs().sum() > 0 and gauss.grad[..., 5:, 0].abs().sum() == 0


@pytest.mark.parametrize("placement", ["true_mode", "by_probability"])
def test_joint_jerk_term_is_the_coarse_samples_third_difference(placement):
    """joint_jerk_weight w adds w x the mean |third difference| of the K coarse samples the
    denoiser starts from: every mode's mean follows y = 0.01 t^3 (third difference 0.06 m
    per step^3 at every step) with sigmas of 1 um, so the term is 0.06 w whatever the
    denoiser does to the samples afterwards, and its gradient reaches the Gaussians."""
    t = 25
    gauss = torch.zeros(4, 6, t, 5)
    gauss[..., 1] = 0.01 * torch.arange(t, dtype=torch.float32) ** 3
    gauss[..., 2:4] = 1e-6
    gauss.requires_grad_(True)
    diff = joint_term(gauss, placement, jerk_weight=2.0)
    assert float(diff.detach()) == pytest.approx(2 * 0.06, rel=1e-3)
    gauss.grad = None
    diff.backward()
    assert gauss.grad[..., 1].abs().sum() > 0
