"""Model pieces against hand computations and closed forms; short real-data training."""
from __future__ import annotations

import csv
import math
import os
import subprocess
import sys

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from c2ftp.config import EDGE  # noqa: E402
from c2ftp.losses.gaussian import bivariate_nll, sample_bivariate  # noqa: E402
from c2ftp.metrics.trajectory import constant_velocity, min_ade_fde, rmse_by_horizon  # noqa: E402
from c2ftp.modules.coarse import CoarseModule  # noqa: E402
from c2ftp.modules.denoiser import Denoiser  # noqa: E402
from c2ftp_runtime.scheduler import Scheduler, linear_betas  # noqa: E402

from .conftest import METRIC_DIR, need, scene_inputs  # noqa: E402


def tensors(n=3, seed=0):
    return tuple(torch.from_numpy(a) for a in scene_inputs(n, seed))


def test_shapes():
    torch.manual_seed(0)
    c, d = CoarseModule(EDGE.model).eval(), Denoiser(EDGE.model, scale=(1.0, 10.0)).eval()
    h, nb, m = tensors(3)
    gauss, p_lat, p_lon = c(h, nb, m)
    assert gauss.shape == (3, 6, 25, 5) and p_lat.shape == (3, 3) and p_lon.shape == (3, 2)
    assert torch.all(gauss[..., 2:4] > 0) and torch.all(gauss[..., 4].abs() < 1)
    assert torch.allclose(CoarseModule.mode_probs(p_lat, p_lon).sum(-1), torch.ones(3))
    chi = d.context(h, nb, m)
    assert chi.shape == (3, EDGE.model.ctx_dim)
    eps = d.estimator(torch.randn(3, 5, 25, 2), chi, torch.full((3,), 0.01))
    assert eps.shape == (3, 5, 25, 2)


@pytest.mark.parametrize("ramp", [False, True])
def test_decoder_means_are_residuals_on_constant_velocity(ramp):
    """A decoder whose output is the constant (1, 1): each mode's mean is constant velocity +
    pos_scale_m, or with residual_ramp + pos_scale_m x t / 25 at future step t."""
    from dataclasses import replace
    c = CoarseModule(replace(EDGE.model, residual_ramp=ramp)).eval()
    with torch.no_grad():
        c.dec_out.weight.zero_()
        c.dec_out.bias.copy_(torch.tensor([1.0, 1.0, 0.0, 0.0, 0.0]))
        h, nb, m = tensors(2)
        gauss, _, _ = c(h, nb, m)
        cv = c.constant_velocity(h)
    t = torch.arange(1, 26, dtype=torch.float32)[:, None] / 25 if ramp else torch.ones(25, 1)
    want = cv[:, None] + torch.tensor(EDGE.model.pos_scale_m) * t
    assert torch.allclose(gauss[..., :2], want.expand(-1, 6, -1, -1), atol=1e-5)


@pytest.mark.parametrize("all_slots", [False, True])
def test_absent_neighbour_changes_nothing(all_slots):
    torch.manual_seed(0)
    c, d = CoarseModule(EDGE.model).eval(), Denoiser(EDGE.model).eval()
    c.encode_all_slots = all_slots
    h, nb, m = tensors(4, seed=1)
    nb2 = nb.clone()
    nb2[~m] = torch.randn_like(nb2[~m]) * 100  # garbage wherever the mask is False
    with torch.no_grad():
        a, b = c(h, nb, m), c(h, nb2, m)
        for x, y in zip(a, b):
            assert torch.equal(x, y)
        assert torch.equal(d.context(h, nb, m), d.context(h, nb2, m))
        m2 = m.clone()
        m2[0, torch.nonzero(~m[0])[0, 0]] = True  # a present neighbour does change things
        assert not torch.equal(c(h, nb2, m2)[0][0], c(h, nb2, m)[0][0])


def test_gathered_and_all_slots_paths_agree():
    torch.manual_seed(0)
    c = CoarseModule(EDGE.model).eval()
    h, nb, m = tensors(4, seed=2)
    with torch.no_grad():
        a = c(h, nb, m)[0]
        c.encode_all_slots = True
        b = c(h, nb, m)[0]
    assert torch.allclose(a, b, atol=1e-5)


@pytest.mark.parametrize("x", [(2.0, 1.5), (0.4, 2.9), (-1.5, 1.2)])  # z_y = -1, 1.8, -1.6
def test_nll_against_hand_computed_bivariate_gaussian(x):
    mu, sx, sy, rho, x = np.array([1.0, 2.0]), 2.0, 0.5, 0.3, np.array(x)
    cov = np.array([[sx * sx, rho * sx * sy], [rho * sx * sy, sy * sy]])
    d = x - mu
    want = math.log(2 * math.pi) + 0.5 * math.log(np.linalg.det(cov)) + 0.5 * d @ np.linalg.solve(cov, d)
    g = torch.tensor([[mu[0], mu[1], sx, sy, rho]], dtype=torch.float64)
    got = bivariate_nll(g, torch.tensor(x[None], dtype=torch.float64))
    assert abs(float(got) - want) < 1e-12


def test_torch_sampler_is_the_runtimes_sample_for_sample():
    """The training sampler and the runtime's numpy twin map the same noise to the same
    points (x = mu + L z, L the Cholesky factor), not only to the same distribution."""
    from c2ftp_runtime.sampling import sample_bivariate as np_sample
    rng = np.random.default_rng(0)
    g = np.concatenate([rng.normal(size=(4, 25, 2)), rng.uniform(0.2, 2, (4, 25, 2)),
                        rng.uniform(-0.9, 0.9, (4, 25, 1))], -1).astype(np.float32)
    z = rng.normal(size=(4, 6, 25, 2)).astype(np.float32)
    got = sample_bivariate(torch.from_numpy(g), torch.from_numpy(z)).numpy()
    np.testing.assert_allclose(got, np_sample(g, z), rtol=1e-5, atol=1e-5)


def test_sampler_covariance():
    g = torch.tensor([[[1.0, -2.0, 2.0, 0.5, -0.6]]], dtype=torch.float64)
    z = torch.randn(1, 200_000, 1, 2, generator=torch.Generator().manual_seed(0), dtype=torch.float64)
    s = sample_bivariate(g, z)[0, :, 0].numpy()
    assert np.allclose(s.mean(0), [1.0, -2.0], atol=0.02)
    cov = np.cov(s.T)
    assert np.allclose(cov, [[4.0, -0.6 * 2 * 0.5], [-0.6, 0.25]], atol=0.03)


def test_torch_refine_matches_scheduler():
    torch.manual_seed(0)
    d = Denoiser(EDGE.model, scale=(2.0, 10.0)).eval()
    h, nb, m = tensors(2)
    samples = torch.randn(2, 4, 25, 2)
    with torch.no_grad():
        chi = d.context(h, nb, m)
        got = d.refine(samples, chi, 3).numpy()
        y = (samples / d.scale).numpy().astype(np.float64)
        for t in d.scheduler.timesteps(3):
            eps = d.estimator(torch.from_numpy(y).float(), chi, torch.full((2,), float(d.scheduler.betas[t]))).numpy()
            y = d.scheduler.step(eps.astype(np.float64), int(t), y)
    assert np.allclose(got, y * np.array([2.0, 10.0]), atol=1e-4)


def test_min_of_k_metrics_tiny():
    fut = np.zeros((1, 25, 2))
    s = np.zeros((1, 2, 25, 2))
    s[0, 0, :, 0] = 3.0  # 3 m off everywhere
    s[0, 1, :, 1] = np.arange(1, 26) * 0.1  # 0.1 m per step drift
    ade, fde = min_ade_fde(s, fut)
    assert np.isclose(fde[0], 0.5) and np.isclose(fde[4], 2.5)
    assert np.isclose(ade[0], np.mean(np.arange(1, 6) * 0.1))
    assert np.isclose(ade[4], min(3.0, np.mean(np.arange(1, 26) * 0.1)))
    pred = np.zeros((2, 25, 2))
    f2 = np.zeros((2, 25, 2))
    f2[0, :, 0] = 3.0
    f2[1, :, 0] = 4.0
    assert np.isclose(rmse_by_horizon(pred, f2)[0], math.sqrt((9 + 16) / 2))
    hist = np.stack([np.zeros(16), np.arange(16) * 2.0 - 30.0], -1)[None]
    assert np.allclose(constant_velocity(hist)[0, :, 1], 2.0 * np.arange(1, 26))


@pytest.fixture(scope="module")
def real_data(tmp_path_factory):
    need(METRIC_DIR)
    from c2ftp.data.prepare import prepare
    out = tmp_path_factory.mktemp("data") / "metric"
    prepare("ngsim-metric", sorted(METRIC_DIR.glob("*.csv"))[:40], out, show_progress=False)
    return out


def _train(real_data, out, stage, epochs, extra=()):
    from c2ftp.cli import main
    rc = main(["train", stage, "--data", str(real_data), "--out", str(out), "--epochs", str(epochs),
               "--max-train-samples", "768", "--batch-size", "64", "--quiet", "--seed", "3", *extra])
    assert rc == 0
    with open(out / f"{stage}_log.csv") as f:
        return list(csv.DictReader(f))


def test_short_training_on_real_data_loss_decreases(real_data, tmp_path):
    rows = _train(real_data, tmp_path / "run", "denoiser", 3)
    losses = [float(r["train_loss"]) for r in rows]
    assert losses[-1] < losses[0]
    rows = _train(real_data, tmp_path / "run", "coarse", 2)
    assert float(rows[-1]["train_loss"]) < float(rows[0]["train_loss"])
    assert (tmp_path / "run" / "coarse_loss.png").stat().st_size > 1000


def test_same_seed_same_result_and_resume(real_data, tmp_path):
    from c2ftp.training.checkpoint import load
    _train(real_data, tmp_path / "a", "vlstm", 2)
    _train(real_data, tmp_path / "b", "vlstm", 2)
    a, b = load(tmp_path / "a" / "vlstm.last.pt"), load(tmp_path / "b" / "vlstm.last.pt")
    for k in a["state_dict"]:
        assert torch.equal(a["state_dict"][k], b["state_dict"][k])
    # 1 epoch + resume to 2 gives the same weights as 2 epochs straight
    _train(real_data, tmp_path / "c", "vlstm", 1)
    _train(real_data, tmp_path / "c", "vlstm", 2, ["--resume"])
    c = load(tmp_path / "c" / "vlstm.last.pt")
    for k in a["state_dict"]:
        assert torch.allclose(a["state_dict"][k], c["state_dict"][k], atol=1e-6)


def test_torchrun_ddp_world_size_2(real_data, tmp_path):
    env = dict(os.environ, OMP_NUM_THREADS="1")
    cmd = [sys.executable, "-m", "torch.distributed.run", "--standalone", "--nproc_per_node", "2",
           "-m", "c2ftp.cli", "train", "vlstm", "--data", str(real_data), "--out", str(tmp_path / "ddp"),
           "--epochs", "1", "--max-train-samples", "512", "--batch-size", "64", "--quiet", "--device", "cpu"]
    r = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=300)
    assert r.returncode == 0, r.stderr[-3000:]
    assert (tmp_path / "ddp" / "vlstm.pt").exists()


def test_joint_objective_adds_the_weighted_coarse_nll():
    from c2ftp.training.objectives import JointObjective, pick_mode, true_mode
    from c2ftp_runtime.featurize import DEFAULT_SPEC
    torch.manual_seed(0)
    coarse = CoarseModule(EDGE.model, DEFAULT_SPEC).eval()
    den = Denoiser(EDGE.model, DEFAULT_SPEC, scale=(1.0, 15.0)).eval()
    h, nb, m = (torch.from_numpy(x) for x in scene_inputs(4, seed=1))
    fut = torch.cumsum(torch.ones(4, 25, 2) * torch.tensor([0.0, 2.0]), dim=1)
    lat, lon = torch.tensor([0, 1, 2, 0]), torch.tensor([0, 0, 1, 1])
    losses = {}
    for w, mse_w in ((0.0, 0.0), (0.7, 0.0), (0.7, 0.3)):  # NLL and mixture-mean MSE weights
        torch.manual_seed(5)  # the same refinement noise for every weight
        obj = JointObjective(coarse, den, k=3, steps=2, coarse_weight=w, mse_weight=mse_w)
        losses[w, mse_w] = float(obj(h, fut, nb, m, lat, lon).detach())
    with torch.no_grad():
        g, p_lat, p_lon = coarse(h, nb, m)
        nll = float(bivariate_nll(pick_mode(g, true_mode(lat, lon, 2)), fut))
        probs = CoarseModule.mode_probs(p_lat, p_lon)
        mean = (probs[:, :, None, None] * g[..., :2]).sum(1)
        cv = coarse.constant_velocity(h)
        at = [4, 9, 14, 19, 24]  # 1, 2, .. 5 s at 5 Hz
        mse = float((((mean - fut)[:, at] ** 2).sum(-1).sum(0) / ((cv - fut)[:, at] ** 2).sum(-1).sum(0)).mean())
    assert losses[0.7, 0.0] - losses[0.0, 0.0] == pytest.approx(0.7 * nll, rel=1e-4)
    assert losses[0.7, 0.3] - losses[0.0, 0.0] == pytest.approx(0.7 * nll + 0.3 * mse, rel=1e-4)
