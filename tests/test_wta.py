"""The winner-takes-all MLP peer baseline (issue 22): loss, parameterisation, training and
``evaluate --wta``, checked on cases whose answer is known by construction."""
from __future__ import annotations

import json

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from c2ftp.cli import main  # noqa: E402
from c2ftp.metrics.trajectory import constant_velocity as cv_numpy  # noqa: E402
from c2ftp.metrics.trajectory import min_ade_fde  # noqa: E402
from c2ftp.modules.wta import WtaMlp, constant_velocity  # noqa: E402
from c2ftp.training.objectives import WtaObjective  # noqa: E402
from c2ftp_runtime.featurize import DEFAULT_SPEC  # noqa: E402
from c2ftp_runtime.synthetic import scene_inputs  # noqa: E402


def synthetic_split(n: int, seed: int) -> dict:
    """Straight driving at 8-25 m/s with a constant longitudinal acceleration each, plus the
    runtime's synthetic neighbours (target frame, metres, 5 Hz): arrays of a prepared split."""
    rng = np.random.default_rng(seed)
    _, nbrs, mask = scene_inputs(n, seed=seed)
    v = rng.uniform(8, 25, n)[:, None]
    acc = rng.uniform(-1.5, 1.0, n)[:, None]
    th = (np.arange(16) - 15) * 0.2
    tf = np.arange(1, 26) * 0.2
    hist = np.stack([np.zeros((n, 16)), v * th], -1)
    fut = np.stack([rng.normal(0, 0.3, (n, 1)) * tf, v * tf + 0.5 * acc * tf ** 2], -1)
    return {"hist": hist.astype(np.float32), "fut": fut.astype(np.float32), "nbrs": nbrs, "nbrs_mask": mask,
            "lat": np.zeros(n, np.int64), "lon": (acc[:, 0] < -0.5).astype(np.int64),
            "recording": np.array(["synthetic"] * n), "vehicle_id": np.arange(n, dtype=np.int64),
            "t_s": np.zeros(n)}


@pytest.fixture(scope="module")
def synth_dir(tmp_path_factory):
    d = tmp_path_factory.mktemp("synth")
    for split, n, seed in (("train", 512, 0), ("val", 96, 1), ("test", 48, 2)):
        np.savez(d / f"{split}.npz", **synthetic_split(n, seed))
    return d


def _train(data, out, seed, epochs=1):
    assert main(["train", "wta", "--data", str(data), "--out", str(out), "--epochs", str(epochs), "--seed", str(seed),
                 "--batch-size", "64", "--max-train-samples", "0", "--quiet", "--device", "cpu",
                 "--train-set", "wta_hidden=64", "--train-set", "early_stop_patience=5"]) == 0
    return out / "wta.pt"


@pytest.fixture(scope="module")
def wta_ckpts(synth_dir, tmp_path_factory):
    d = tmp_path_factory.mktemp("wta")
    return [_train(synth_dir, d / f"seed{s}", s) for s in (0, 1)]


def test_shapes_and_inputs():
    torch.manual_seed(0)
    m = WtaMlp(k=20, hidden=512, layers=3, spec=DEFAULT_SPEC).eval()
    assert m.in_dim == 16 * 2 + 2 + 39 * 16 * 2 + 39
    hist, nbrs, mask = (torch.from_numpy(x) for x in scene_inputs(5, seed=3, present=0.4))
    traj, logits = m(hist, nbrs, mask)
    assert traj.shape == (5, 20, 25, 2) and logits.shape == (5, 20)
    # neighbour values in empty cells do not matter: they enter as zeros
    junk = torch.where(mask[:, :, None, None], nbrs, torch.full_like(nbrs, 123.0))
    t2, l2 = m(hist, junk, mask)
    assert torch.equal(traj, t2) and torch.equal(logits, l2)
    # ... but the mask itself and the occupied neighbours do
    assert not torch.allclose(m(hist, nbrs * 1.1, mask)[0], traj)
    # the scaled inputs are O(1): positions / (1, 20) m, velocity / (1, 20) m/s
    f = m.features(hist, nbrs, mask)
    vel = (hist[:, -1] - hist[:, -2]) / 0.2 / torch.tensor([1.0, 20.0])
    assert torch.allclose(f[:, 32:34], vel) and torch.equal(f[:, -39:], mask.float())
    assert torch.allclose(f[:, :32], (hist / torch.tensor([1.0, 20.0])).reshape(5, 32))
    # 3 x 512 ReLU layers; the position scale is the preset's, not a weight of the checkpoint
    assert [x.out_features for x in m.body if isinstance(x, torch.nn.Linear)] == [512] * 3
    assert sum(isinstance(x, torch.nn.ReLU) for x in m.body) == 3 and "pos_scale" not in m.state_dict()


def test_zero_residuals_are_exactly_constant_velocity():
    hist = torch.from_numpy(synthetic_split(6, 4)["hist"])
    hist[:, :, 0] += torch.linspace(-1, 1, 16)  # some lateral motion too
    m = WtaMlp(k=4, hidden=16, layers=1)
    traj = m.integrate(hist, torch.zeros(6, 4, 25, 2))
    cv = constant_velocity(hist, 25)
    assert torch.equal(traj, cv[:, None].expand_as(traj))
    assert np.allclose(cv.numpy(), cv_numpy(hist.numpy()), atol=1e-5)
    # a model whose trajectory head outputs zero predicts constant velocity with every head
    with torch.no_grad():
        m.traj_head.weight.zero_()
        m.traj_head.bias.zero_()
    _, nbrs, mask = (torch.from_numpy(x) for x in scene_inputs(6, seed=1))
    assert torch.equal(m(hist, nbrs, mask)[0], cv[:, None].expand(-1, 4, -1, -1))


def test_residuals_are_velocities_integrated_over_the_steps():
    hist = torch.zeros(1, 16, 2)
    m = WtaMlp(k=1, hidden=8, layers=1)
    res = torch.zeros(1, 1, 25, 2)
    res[..., 1] = 0.05  # 0.05 x 20 m/s = 1 m/s more than constant velocity, every step
    traj = m.integrate(hist, res)[0, 0]
    assert torch.allclose(traj[:, 1], 0.2 * torch.arange(1, 26, dtype=torch.float32), atol=1e-6)
    assert torch.equal(traj[:, 0], torch.zeros(25))
    res = torch.zeros(1, 1, 25, 2)
    res[0, 0, 10, 0] = 1.0  # one step of 1 m/s lateral: a 0.2 m shift from step 11 on
    traj = m.integrate(hist, res)[0, 0]
    assert torch.equal(traj[:10, 0], torch.zeros(10)) and torch.allclose(traj[10:, 0], torch.full((15,), 0.2))


def test_wta_loss_takes_the_best_head_and_targets_its_index():
    torch.manual_seed(0)
    b, k = 4, 20
    fut = torch.randn(b, 25, 2) * 5
    traj = fut[:, None] + 1.0 + torch.rand(b, k, 25, 2)  # every head at least 1 m off per axis
    traj[1, 3] = fut[1]  # head 3 of sample 1 is exactly the truth
    traj[2, 7] = fut[2] + 0.5  # sample 2's best head is 7, at ADE 0.5 sqrt(2)
    traj.requires_grad_(True)
    logits = torch.randn(b, k, requires_grad=True)
    t = WtaObjective.terms(WtaObjective(None), traj, logits, fut)
    r = t["reg_per_sample"].detach()
    assert t["winner"][1] == 3 and t["winner"][2] == 7
    assert float(r[1]) == 0.0
    assert float(r[2]) == pytest.approx(0.5 * 2 ** 0.5, rel=1e-5)
    ade = (traj - fut[:, None]).norm(dim=-1).mean(-1)
    assert torch.equal(t["winner"], ade.argmin(-1))
    assert float(t["reg"].detach()) == pytest.approx(float(ade.detach().min(-1).values.mean()), rel=1e-6)
    want_ce = -torch.log_softmax(logits, -1)[torch.arange(b), t["winner"]].mean()
    assert float(t["ce"].detach()) == pytest.approx(float(want_ce.detach()), rel=1e-6)
    # the regression gradient reaches the winners only; the CE gradient every logit
    (t["reg"] + t["ce"]).backward()
    g = traj.grad.abs().sum((-1, -2))  # [B, K]
    winners = torch.zeros(b, k, dtype=torch.bool)
    winners[torch.arange(b), t["winner"]] = True
    assert torch.all(g[~winners] == 0) and torch.all(g[[0, 2, 3]][winners[[0, 2, 3]]] > 0)
    assert torch.all(g[1] == 0)  # sample 1's winner is exact: distance 0, no gradient (and no NaN)
    assert torch.isfinite(logits.grad).all() and torch.all(logits.grad != 0)
    # the objective = the winner's ADE + ce_weight x the CE
    model = WtaMlp(k=k, hidden=16, layers=1).eval()
    hist, nbrs, mask = (torch.from_numpy(x) for x in scene_inputs(b, seed=0))
    obj = WtaObjective(model, ce_weight=0.25)
    with torch.no_grad():
        tr, lg = model(hist, nbrs, mask)
        parts = obj.terms(tr, lg, fut)
        assert float(obj(hist, fut, nbrs, mask, None, None)) == pytest.approx(
            float(parts["reg"] + 0.25 * parts["ce"]), rel=1e-6)


def test_build_report_wta_known_answers():
    from c2ftp.evaluation.report import build_report
    s = synthetic_split(30, 5)
    fut, hist = s["fut"], s["hist"]
    k = np.repeat(fut[:, None], 20, 1)
    refined = k + 3.0
    exact = k.copy()
    exact[:, :19] += 5.0  # one exact head of 20
    off = k + np.array([0.0, 3.0], np.float32)  # every head 3 m off along travel
    rep = build_report(fut, refined, refined, refined[:, 0], hist, 3, 20, wta={"seed0": exact, "seed4": off})
    m = rep["models"]
    assert np.allclose(m["wta_mlp_seed0"]["minADE"], 0.0) and np.allclose(m["wta_mlp_seed4"]["minFDE"], 3.0)
    assert np.allclose(m["wta_mlp"]["minADE"], 1.5) and rep["miss_rate_2m"]["wta_mlp_seed4"] == 1.0
    assert rep["miss_rate_2m"]["wta_mlp"] == 0.5 and rep["miss_rate_2m"]["wta_mlp_seed0"] == 0.0
    assert np.allclose(rep["wta_mlp_training_seeds"]["minADE_std"], 1.5)
    one = build_report(fut, refined, refined, refined[:, 0], hist, 3, 20, wta=exact)
    assert set(one["models"]) >= {"wta_mlp", "c2ftp", "cv_grid", "cv"} and "wta_mlp_seed0" not in one["models"]
    assert "wta_mlp" not in build_report(fut, refined, refined, refined[:, 0], hist, 3, 20)["models"]


def test_one_epoch_training_writes_a_small_rebuildable_checkpoint(wta_ckpts, synth_dir):
    from c2ftp.data.samples import SampleSet
    from c2ftp.training.checkpoint import build_model, load
    ck = load(wta_ckpts[0])
    assert ck["model_kind"] == "wta" and ck["stage"] == "wta" and ck["seed"] == 0
    assert "optimizer" not in ck and len(ck["history"]) == 1 and np.isfinite(ck["best_metric"])
    assert (wta_ckpts[0].parent / "wta.last.pt").exists() and (wta_ckpts[0].parent / "wta_log.csv").exists()
    assert ck["preset"]["train"]["wta_hidden"] == 64
    model, preset = build_model(ck)
    assert isinstance(model, WtaMlp) and model.k == preset.train.wta.k == 20
    # the validation metric is minADE + minFDE at 5 s on the val split (here all of it)
    v = SampleSet.load(synth_dir / "val.npz")
    with torch.no_grad():
        traj = model(*(torch.from_numpy(x) for x in (v.hist, v.nbrs, v.nbrs_mask)))[0].numpy()
    ade, fde = min_ade_fde(traj, v.fut)
    assert ck["best_metric"] == pytest.approx(ade[-1] + fde[-1], rel=1e-4)
    assert not torch.equal(load(wta_ckpts[1])["state_dict"]["traj_head.weight"], ck["state_dict"]["traj_head.weight"])


def test_evaluate_with_wta_checkpoints(tiny_bundle, wta_ckpts, synth_dir, tmp_path, capsys):
    from c2ftp.data.samples import SampleSet
    from c2ftp.evaluation.cli import predict_wta
    _, bundle = tiny_bundle
    test = synth_dir / "test.npz"
    base = ["evaluate", "--bundle", str(bundle), "--data", str(test), "--steps", "3", "--threads", "1"]
    assert main([*base, "--wta", str(wta_ckpts[0]), "--json", str(tmp_path / "one.json")]) == 0
    assert "| wta_mlp | minADE |" in capsys.readouterr().out
    one = json.loads((tmp_path / "one.json").read_text())
    s = SampleSet.load(test)
    ade, fde = min_ade_fde(predict_wta(wta_ckpts[0], s), s.fut)
    assert np.allclose(one["models"]["wta_mlp"]["minADE"], ade) and np.allclose(one["models"]["wta_mlp"]["minFDE"], fde)
    assert 0.0 <= one["miss_rate_2m"]["wta_mlp"] <= 1.0 and len(one["models"]["wta_mlp"]["minADE"]) == 5
    assert {"c2ftp", "cv_grid", "cv"} <= set(one["models"])
    both = ",".join(map(str, wta_ckpts))
    assert main([*base, "--wta", both, "--seeds", "0,1", "--json", str(tmp_path / "two.json")]) == 0
    two = json.loads((tmp_path / "two.json").read_text())
    m = two["models"]
    assert np.allclose(m["wta_mlp_seed0"]["minADE"], ade)
    assert np.allclose(m["wta_mlp"]["minFDE"], (np.array(m["wta_mlp_seed0"]["minFDE"]) + m["wta_mlp_seed1"]["minFDE"]) / 2)
    assert two["miss_rate_2m"]["wta_mlp"] == pytest.approx(
        (two["miss_rate_2m"]["wta_mlp_seed0"] + two["miss_rate_2m"]["wta_mlp_seed1"]) / 2)
    assert np.allclose(two["spread"]["wta_mlp"]["minADE"]["std"], 0.0)  # sampling seeds do not touch it
    assert two["wta_mlp_training_seeds"]["checkpoints"] == ["seed0", "seed1"]
