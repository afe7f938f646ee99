"""The joint stage and stage 3 of `c2ftp train` run in-process on a small synthetic split
from an untrained run: each writes its own checkpoint with its provenance, trains only what
it should (the joint stage the coarse module through a frozen denoiser, stage 3 the denoiser
from the frozen joint coarse module), and honours its overrides."""
from __future__ import annotations

import csv

import numpy as np
import pytest
import torch

from c2ftp.cli import main
from c2ftp.config import get_preset
from c2ftp.training import checkpoint
from c2ftp_runtime.synthetic import scene_inputs


def split(n, seed):
    """n synthetic samples: random-walk histories, futures continuing the last step."""
    hist, nbrs, mask = scene_inputs(n, seed=seed, present=0.2)
    v = hist[:, -1] - hist[:, -2]
    fut = (v[:, None] * np.arange(1, 26, dtype=np.float32)[None, :, None]).astype(np.float32)
    rng = np.random.default_rng(seed)
    return dict(hist=hist, fut=fut, nbrs=nbrs, nbrs_mask=mask, lat=rng.integers(0, 3, n), lon=rng.integers(0, 2, n),
                recording=np.zeros(n, np.int64), vehicle_id=np.arange(n), t_s=np.zeros(n))


def write_splits(d, **sizes):
    """write_splits(dir, train=48, val=24): each split's .npz of that many synthetic samples."""
    for i, (name, n) in enumerate(sizes.items()):
        np.savez(d / f"{name}.npz", **split(n, i + 1))
    return d


@pytest.fixture(scope="module")
def data(tmp_path_factory):
    return write_splits(tmp_path_factory.mktemp("synthetic"), train=48, val=24)


@pytest.fixture()
def fit_calls(monkeypatch):
    """The keyword arguments of every training-loop call the CLI makes (the loop itself not run)."""
    from c2ftp.training import cli as tcli
    calls = []
    monkeypatch.setattr(tcli, "fit", lambda **kw: calls.append(kw))
    return calls


def weights(path):
    return {k: v.clone() for k, v in checkpoint.load(path)["state_dict"].items()}


def same(a, b):
    return all(torch.equal(a[k], b[k]) for k in a)


def train(data, run, stage, *extra):
    rc = main(["train", stage, "--data", str(data), "--out", str(run), "--epochs", "1", "--batch-size", "16",
               "--quiet", "--seed", "5", *extra])
    assert rc == 0
    with open(run / f"{stage}_log.csv") as f:
        return list(csv.DictReader(f))


@pytest.mark.parametrize("placement,noise", [("by_probability", "latin_hypercube"), ("true_mode", "independent")])
def test_joint_stage_trains_the_coarse_module_through_the_frozen_denoiser(data, tmp_path, placement, noise):
    run = checkpoint.save_untrained_run(tmp_path / "run", get_preset("edge"))
    c0, d0 = weights(run / "coarse.pt"), weights(run / "denoiser.pt")
    rows = train(data, run, "joint", "--train-set", f"joint_placement={placement}", "--train-set", f"joint_noise={noise}",
                 "--train-set", "joint_k=4", "--train-set", "joint_steps=2", "--max-train-samples", "32")
    ck = checkpoint.load(run / "joint.pt")
    assert ck["model_kind"] == "coarse" and ck["stage"] == "joint"
    assert ck["denoiser_file"] == str(run / "denoiser.pt")
    assert ck["preset"]["train"]["joint_placement"] == placement and ck["preset"]["train"]["joint_k"] == 4
    assert not same(c0, ck["state_dict"])  # the coarse module trained ...
    assert same(d0, weights(run / "denoiser.pt")) and same(c0, weights(run / "coarse.pt"))  # ... nothing else
    assert len(rows) == 1 and float(rows[0]["val_metric"]) > 0  # the refined min-of-K ADE, metres
    assert np.isfinite(float(rows[0]["train_loss"]))


def test_joint_validation_is_fixed_draws_so_reruns_agree(data, tmp_path):
    args = ("--train-set", "joint_k=4", "--train-set", "joint_steps=2", "--max-train-samples", "16")
    vals = []
    for name in ("a", "b"):
        run = checkpoint.save_untrained_run(tmp_path / name, get_preset("edge"))
        vals.append(train(data, run, "joint", *args)[0]["val_metric"])
    assert vals[0] == vals[1]


def test_refine_stage_trains_the_denoiser_from_the_joint_coarse_module(data, tmp_path, capsys):
    run = checkpoint.save_untrained_run(tmp_path / "run", get_preset("edge"))
    train(data, run, "joint", "--train-set", "joint_k=4", "--train-set", "joint_steps=2", "--max-train-samples", "16")
    j0, d0 = weights(run / "joint.pt"), weights(run / "denoiser.pt")
    capsys.readouterr()
    rows = train(data, run, "refine", "--train-set", "joint_k=4", "--train-set", "refine_taus=2,3",
                 "--model-set", "eps_basis=4", "--max-train-samples", "32")
    out = capsys.readouterr().out
    ck = checkpoint.load(run / "refine.pt")
    assert ck["model_kind"] == "denoiser" and ck["stage"] == "refine"
    assert ck["coarse_file"] == str(run / "joint.pt") and ck["init"] == str(run)
    assert ck["preset"]["model"]["eps_basis"] == 4  # the override reaches the denoiser ...
    assert checkpoint.load(run / "denoiser.pt")["preset"]["model"]["eps_basis"] != 4  # ... not stage 1's file
    assert ck["scale"] == checkpoint.load(run / "denoiser.pt")["scale"]
    assert not same(d0, ck["state_dict"]) and same(j0, weights(run / "joint.pt")) and same(d0, weights(run / "denoiser.pt"))
    assert "tau 2: minADE" in out and "tau 3: minADE" in out and "coarse samples: minADE" in out
    assert len(rows) == 1 and np.isfinite(float(rows[0]["val_metric"]))
    d, _ = checkpoint.build_model(ck)  # rebuilds from its own preset
    assert d.cfg.eps_basis == 4


def test_refine_near_weight_reaches_the_objective_and_its_validation(data, tmp_path, capsys):
    """With no learning (lr 0) the two runs validate the same refined samples: the near term,
    weighted 1000, is all the difference."""
    vals = {}
    for w in (0, 1000):
        run = checkpoint.save_untrained_run(tmp_path / f"w{w}", get_preset("edge"))
        capsys.readouterr()
        rows = train(data, run, "refine", "--train-set", "joint_k=4", "--train-set", "refine_taus=2",
                     "--train-set", "refine_lr=0", "--train-set", f"refine_near_weight={w}", "--max-train-samples", "16")
        assert "minADE@1s" in capsys.readouterr().out
        vals[w] = float(rows[0]["val_metric"])
    assert vals[1000] > vals[0] + 1.0


def test_refine_without_a_joint_stage_starts_from_coarse(data, tmp_path):
    run = checkpoint.save_untrained_run(tmp_path / "run", get_preset("edge"))
    train(data, run, "refine", "--train-set", "joint_k=4", "--train-set", "refine_taus=1", "--max-train-samples", "16")
    assert checkpoint.load(run / "refine.pt")["coarse_file"] == str(run / "coarse.pt")


def test_refine_from_another_runs_init_and_its_samples_per_epoch(data, tmp_path, monkeypatch):
    """--init: the coarse module and stage-1 denoiser come from that run; the epoch's sample
    count is --max-train-samples, else refine_samples_per_epoch."""
    from c2ftp.training import cli as tcli
    init = checkpoint.save_untrained_run(tmp_path / "init", get_preset("edge"))
    out = tmp_path / "out"
    train(data, out, "refine", "--init", str(init), "--train-set", "joint_k=4", "--train-set", "refine_taus=1",
          "--max-train-samples", "16")
    ck = checkpoint.load(out / "refine.pt")
    assert ck["init"] == str(init) and ck["coarse_file"] == str(init / "coarse.pt")
    seen = []
    monkeypatch.setattr(tcli, "fit", lambda **kw: seen.append(kw["samples_per_epoch"]))
    for extra in (["--max-train-samples", "16"], ["--train-set", "refine_samples_per_epoch=12"]):
        assert main(["train", "refine", "--data", str(data), "--out", str(init), "--quiet",
                     "--train-set", "joint_k=4", *extra]) == 0
    assert seen == [16, 12]


def test_refine_keeps_the_stage_1_denoisers_architecture(data, tmp_path):
    """A stage-1 denoiser narrower than the command's preset: refine.pt records the denoiser's
    own architecture, so it builds and loads."""
    from dataclasses import replace
    p = get_preset("edge")
    run = checkpoint.save_untrained_run(tmp_path / "run", replace(p, model=replace(p.model, ctx_dim=64, ctx_ff_dim=64)))
    train(data, run, "refine", "--train-set", "joint_k=4", "--train-set", "refine_taus=1", "--max-train-samples", "16")
    den, _ = checkpoint.build_model(checkpoint.load(run / "refine.pt"))
    assert den.cfg.ctx_dim == 64 and den.cfg.ctx_ff_dim == 64


def test_joint_weights_reach_the_objective(data, tmp_path, fit_calls):
    run = checkpoint.save_untrained_run(tmp_path / "run", get_preset("edge"))
    assert main(["train", "joint", "--data", str(data), "--out", str(run), "--quiet", "--train-set", "joint_near_weight=0.4",
                 "--train-set", "joint_jerk_weight=0.7"]) == 0
    obj = fit_calls[0]["objective"]
    assert obj.near_weight == 0.4 and obj.jerk_weight == 0.7


def test_validation_keeps_at_most_val_max_distinct_samples_in_order(monkeypatch):
    from c2ftp.data.samples import SampleSet
    from c2ftp.training import cli as tcli
    monkeypatch.setattr(tcli, "VAL_MAX", 10)
    s = SampleSet(**split(24, 3))
    picked = {seed: tcli.val_subset(s, seed).vehicle_id.tolist() for seed in (0, 1)}
    sub = tcli.val_subset(s, 0).vehicle_id
    assert len(sub) == 10 and len(set(sub.tolist())) == 10 and (np.diff(sub) > 0).all()
    assert picked[0] != picked[1] and tcli.val_subset(s, 0).vehicle_id.tolist() == picked[0]
    assert tcli.val_subset(s.subset(np.arange(10)), 5).vehicle_id.tolist() == list(range(10))  # VAL_MAX: all kept


@pytest.mark.parametrize("stage", ["coarse", "joint", "refine"])
def test_the_c2ftp_stages_hand_the_training_settings_to_the_loop(data, tmp_path, fit_calls, stage):
    """What the loop is given: the batch and epoch sizes, the schedule (step decay, cosine,
    patience), clipping, weight decay, the augmentations, --seed / --resume / --quiet."""
    from c2ftp.data.augment import Augment
    run = checkpoint.save_untrained_run(tmp_path / "run", get_preset("edge"))
    sets = {"lr_decay": 0.3, "lr_decay_every": 3, "grad_clip": 2.5, "weight_decay": 0.01, "lr_schedule": "cosine",
            "early_stop_patience": 4, "aug_mirror_p": 0.25, "aug_speed_range": 0.1, "aug_truncate_p": 0.2}
    extra = [x for k, v in sets.items() for x in ("--train-set", f"{k}={v}")]
    assert main(["train", stage, "--data", str(data), "--out", str(run), "--batch-size", "8", "--seed", "9",
                 "--resume", "--quiet", "--max-train-samples", "16", *extra]) == 0
    kw = fit_calls[0]
    assert (kw["batch_size"], kw["samples_per_epoch"], kw["seed"], kw["resume"], kw["quiet"]) == (8, 16, 9, True, True)
    assert (kw["decay"], kw["decay_every"], kw["grad_clip"], kw["weight_decay"]) == (0.3, 3, 2.5, 0.01)
    assert (kw["lr_schedule"], kw["patience"], kw["device"].type) == ("cosine", 4, "cpu")
    assert kw["augment"] == Augment(0.25, 0.1, 0.2)
    assert kw["run_dir"] == run and len(kw["train"]) == 48
    if stage == "refine":  # its objective draws the coarse samples and the taus from the seed
        assert kw["objective"].seed == 9


def test_joint_keeps_the_coarse_modules_architecture(data, tmp_path, capsys):
    """A coarse.pt with the residual ramp (a field that changes no weight shape): joint.pt
    records and rebuilds it without being told; a --model-set that disagrees is refused,
    naming both values, before anything is trained."""
    from dataclasses import replace
    p = get_preset("edge")
    run = checkpoint.save_untrained_run(tmp_path / "run", replace(p, model=replace(p.model, residual_ramp=True)))
    train(data, run, "joint", "--max-train-samples", "16", "--train-set", "joint_k=4", "--train-set", "joint_steps=2")
    coarse, _ = checkpoint.build_model(checkpoint.load(run / "joint.pt"))
    assert coarse.cfg.residual_ramp is True
    (run / "joint.pt").unlink()
    assert main(["train", "joint", "--data", str(data), "--out", str(run), "--quiet", "--model-set", "residual_ramp=false"]) == 2
    err = capsys.readouterr().err
    assert "--model-set residual_ramp=False: the joint stage continues" in err and "which has residual_ramp=True" in err
    assert not (run / "joint.pt").exists()


def test_joint_accepts_an_agreeing_or_a_denoiser_model_set_and_its_own_epoch_size(data, tmp_path, fit_calls):
    """Only a coarse field that disagrees with coarse.pt is refused: the same value, or a field
    of the denoiser's (the joint stage leaves the denoiser as stage 1 built it), trains. Without
    --max-train-samples an epoch draws joint_samples_per_epoch, else samples_per_epoch."""
    from dataclasses import replace
    p = get_preset("edge")
    run = checkpoint.save_untrained_run(tmp_path / "run", replace(p, model=replace(p.model, residual_ramp=True)))
    base = ["train", "joint", "--data", str(data), "--out", str(run), "--quiet"]
    assert main([*base, "--model-set", "residual_ramp=true", "--model-set", "eps_basis=4",
                 "--train-set", "joint_samples_per_epoch=12", "--train-set", "samples_per_epoch=20"]) == 0
    assert main([*base, "--train-set", "joint_samples_per_epoch=0", "--train-set", "samples_per_epoch=20"]) == 0
    assert [kw["samples_per_epoch"] for kw in fit_calls] == [12, 20]


def test_stage_specific_settings_reach_the_objective_and_the_loop(data, tmp_path, fit_calls):
    """Lateral weighting from the training split's label frequencies (coarse and joint); the
    coarse stage's point-forecast warm-up: the mse term on for epochs below coarse_mse_epochs
    and the best epoch chosen after them; the denoiser's position scale: the std of the
    training futures per axis."""
    from c2ftp.data.samples import SampleSet
    from c2ftp.training.objectives import LateralWeighting
    run = checkpoint.save_untrained_run(tmp_path / "run", get_preset("edge"))
    lat = ["--train-set", "lat_focal_gamma=2.0", "--train-set", "lat_balance=0.5"]
    for stage, extra in (("coarse", ["--train-set", "coarse_mse_epochs=2"]), ("joint", []), ("denoiser", [])):
        assert main(["train", stage, "--data", str(data), "--out", str(run), "--quiet", *lat, *extra]) == 0
    coarse, joint, den = fit_calls
    tr = SampleSet.load(data / "train.npz")
    want = LateralWeighting.from_frequencies(2.0, tr.lat, 3, 0.5)
    for kw in (coarse, joint):
        got = kw["objective"].lat_weighting
        assert got.gamma == 2.0 and torch.allclose(got.class_weight, want.class_weight)
    assert coarse["select_from_epoch"] == 2
    obj = coarse["objective"]
    on = []
    for epoch in range(4):
        coarse["on_epoch_start"](epoch)
        on.append(bool(obj.use_mse))
    assert on == [True, True, False, False]
    std = tr.fut.reshape(-1, 2).std(axis=0)
    assert den["model"].scale.tolist() == pytest.approx(std.tolist()) and den["payload"]["scale"] == pytest.approx(std.tolist())


def test_joint_from_another_runs_init(data, tmp_path):
    init = checkpoint.save_untrained_run(tmp_path / "init", get_preset("edge"))
    out = tmp_path / "out"
    train(data, out, "joint", "--init", str(init), "--train-set", "joint_k=4", "--train-set", "joint_steps=1",
          "--max-train-samples", "16")
    assert checkpoint.load(out / "joint.pt")["denoiser_file"] == str(init / "denoiser.pt")
    assert not (out / "coarse.pt").exists()


def test_provenance_reads_each_data_directorys_summary(tmp_path):
    from c2ftp.training.cli import provenance
    a, b = tmp_path / "a", tmp_path / "b"
    a.mkdir(), b.mkdir()
    (a / "summary.json").write_text('{"source": "ngsim-metric", "files": ["x", "y"], '
                                    '"splits": {"train": {"samples": 7}, "val": {"samples": 2}}}')
    assert provenance([a, b]) == [{"dir": str(a), "source": "ngsim-metric", "files": 2,
                                   "samples": {"train": 7, "val": 2}}, {"dir": str(b)}]
    (b / "summary.json").write_text('{"source": "mona"}')  # an older summary: no files or splits listed
    assert provenance([b]) == [{"dir": str(b), "source": "mona", "files": 0, "samples": {}}]


def test_wta_stage_trains_with_the_presets_cross_entropy_weight(data, tmp_path, fit_calls):
    assert main(["train", "wta", "--data", str(data), "--out", str(tmp_path / "w"), "--quiet",
                 "--train-set", "wta_ce_weight=0.37", "--train-set", "wta_hidden=8"]) == 0
    (kw,) = fit_calls
    assert kw["objective"].ce_weight == 0.37 and kw["model_kind"] == "wta"


def test_repeat_raises_one_directorys_share_of_the_training_set_only(tmp_path, fit_calls, capsys, monkeypatch):
    a, b = tmp_path / "a", tmp_path / "b"
    a.mkdir(), b.mkdir()
    write_splits(a, train=12, val=6)
    np.savez(b / "train.npz", **split(5, 7)), np.savez(b / "val.npz", **split(4, 8))
    base = ["train", "vlstm", "--data", str(a), str(b), "--out", str(tmp_path / "r"), "--quiet"]
    from c2ftp.training import cli as tcli
    loads = []
    real_load = tcli.load_split
    monkeypatch.setattr(tcli, "load_split", lambda dirs, split: loads.append((list(map(str, dirs)), split)) or real_load(dirs, split))
    assert main([*base, "--repeat", f"{b}=3"]) == 0
    assert loads == [([str(a)], "train"), ([str(b)], "train"), ([str(a), str(b)], "val")]  # each read once; val as given
    (kw,) = fit_calls
    b_hist = torch.from_numpy(split(5, 7)["hist"])
    assert len(kw["train"]) == 12 + 3 * 5  # a once, then b three times over
    assert torch.equal(kw["train"].hist[12:], torch.cat([b_hist] * 3))
    assert kw["payload"]["data"] == [{"dir": str(a)}, {"dir": str(b), "repeat": 3}]
    for bad, says in ((f"{b}=0", f"--repeat '{b}=0'; expected DIR=N with N a whole number >= 1"),
                      (str(b), f"--repeat '{b}'; expected DIR=N"),
                      (f"{b}=\u00b2", f"--repeat '{b}=\u00b2'; expected DIR=N"),
                      (f"{tmp_path}/c=2", f"'{tmp_path}/c' is not a --data directory; expected one of ['{a}', '{b}']")):
        assert main([*base, "--repeat", bad]) == 2
        assert says in capsys.readouterr().err
    assert main([*base, "--repeat", f"{b}=2", "--repeat", f"{b}=3"]) == 2
    assert f"'{b}' has a repeat already (2); expected one per directory" in capsys.readouterr().err
    assert main(["train", "vlstm", "--data", str(a), str(b), str(a), "--out", str(tmp_path / "r"), "--quiet"]) == 2
    assert "a directory given twice; expected each once" in capsys.readouterr().err
    assert len(fit_calls) == 1


def test_a_stage_records_its_preset_overrides_and_data(data, tmp_path):
    run = tmp_path / "run"
    train(data, run, "vlstm", "--train-set", "lr_schedule=cosine", "--model-set", "enc_dim=16", "--max-train-samples", "16")
    ck = checkpoint.load(run / "vlstm.pt")
    assert ck["preset"]["train"]["lr_schedule"] == "cosine" and ck["preset"]["model"]["enc_dim"] == 16
    assert ck["preset"]["train"]["batch_size"] == 16 and ck["preset"]["train"]["samples_per_epoch"] == 16
    assert ck["seed"] == 5 and ck["data"] == [{"dir": str(data)}] and ck["model_kind"] == "vlstm"
    m, _ = checkpoint.build_model(ck)
    assert m.enc.hidden_size == 16


def test_bad_device_and_overrides_are_refused(data, tmp_path, capsys):
    assert main(["train", "vlstm", "--data", str(data), "--out", str(tmp_path / "r"), "--device", "gpu0"]) == 2
    assert "--device 'gpu0'; expected cpu, cuda or cuda:N" in capsys.readouterr().err
    assert main(["train", "vlstm", "--data", str(data), "--out", str(tmp_path / "r"), "--train-set",
                 "lr_schedule=linear"]) == 2
    assert "lr_schedule='linear'; expected one of" in capsys.readouterr().err
    for bad, says in (("k=0", "k=0; expected at least 1 sample per target"), ("eta=1.5", "eta=1.5; expected 0"),
                      ("num_diffusion_steps=0", "num_diffusion_steps=0; expected at least 1")):
        assert main(["train", "vlstm", "--data", str(data), "--out", str(tmp_path / "r"), "--model-set", bad]) == 2
        assert says in capsys.readouterr().err
    assert not (tmp_path / "r" / "vlstm.pt").exists()


def test_resume_with_another_repeat_is_refused_through_the_cli(tmp_path, capsys):
    a, b = tmp_path / "a", tmp_path / "b"
    a.mkdir(), b.mkdir()
    write_splits(a, train=12, val=6), write_splits(b, train=8, val=4)
    base = ["train", "vlstm", "--data", str(a), str(b), "--out", str(tmp_path / "r"), "--quiet", "--epochs", "1",
            "--batch-size", "4", "--resume"]
    assert main([*base, "--repeat", f"{b}=2"]) == 0
    assert main([*base, "--epochs", "2"]) == 2
    err = capsys.readouterr().err
    assert f"data: the run's [{{'dir': '{a}'}}, {{'dir': '{b}', 'repeat': 2}}], this command's [{{'dir': '{a}'}}, {{'dir': '{b}'}}]" in err
    assert len(checkpoint.load(tmp_path / "r" / "vlstm.last.pt")["history"]) == 1
    assert main([*base, "--repeat", f"{b}=2", "--epochs", "2"]) == 0  # the same run goes on
    assert len(checkpoint.load(tmp_path / "r" / "vlstm.last.pt")["history"]) == 2


def test_coarse_warm_start_begins_from_inits_weights_under_the_jobs_base(data, tmp_path, fit_calls, capsys):
    """``train coarse --init RUN``: the module handed to the loop holds RUN's coarse.pt weights
    exactly, built with this job's model config (a new kinematic base changes no weight shape);
    the checkpoint's payload names the file. A coarse.pt of other sizes is refused, naming it."""
    from dataclasses import replace
    p = get_preset("edge")
    init = checkpoint.save_untrained_run(tmp_path / "init", p)
    ck = checkpoint.load(init / "coarse.pt")  # weights no fresh module of any seed has
    ck["state_dict"] = {k: v + 0.25 if v.is_floating_point() else v for k, v in ck["state_dict"].items()}
    torch.save(ck, init / "coarse.pt")
    want = weights(init / "coarse.pt")
    args = ["train", "coarse", "--data", str(data), "--out", str(tmp_path / "out"), "--quiet", "--init", str(init),
            "--model-set", "kinematic_base=ctrv", "--model-set", "base_yaw_deadzone_rad_s=0.08"]
    assert main(args) == 0
    kw = fit_calls[-1]
    got = kw["model"].state_dict()
    assert set(got) == set(want) and all(torch.equal(got[k], want[k]) for k in want)
    assert kw["model"].cfg.kinematic_base == "ctrv" and kw["model"].cfg.base_yaw_deadzone_rad_s == 0.08
    assert kw["payload"]["init_file"] == str(init / "coarse.pt")
    assert main(["train", "coarse", "--data", str(data), "--out", str(tmp_path / "cold"), "--quiet"]) == 0
    cold = fit_calls[-1]["model"].state_dict()
    assert not all(torch.equal(cold[k], want[k]) for k in want) and "init_file" not in fit_calls[-1]["payload"]
    other = checkpoint.save_untrained_run(tmp_path / "other", replace(p, model=replace(p.model, enc_dim=p.model.enc_dim + 8)))
    assert main([*args[:-5], str(other)]) == 2
    err = capsys.readouterr().err
    assert f"--init {other}" in err and "expected the same sizes" in err
