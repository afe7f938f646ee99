"""The training recipe as code (c2ftp/training/recipes.py): `edge` holds the settings the
Makefile's flags gave each stage (and nothing else differs from the edge preset), `c2ftp train
--recipe` hands them to the training loop, and `make train-edge` runs the recipe."""
from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from c2ftp.cli import STAGES, build_parser, main
from c2ftp.config import EDGE as EDGE_PRESET
from c2ftp.config import ConfigError, TrainConfig
from c2ftp.training.recipes import ALL, EDGE, RECIPES, US101, US101_ONLY, Step

ROOT = Path(__file__).resolve().parents[1]

# every flat setting of each edge stage that is not the edge preset's (the Makefile's old
# COARSE / JOINT / REFINE / AUG / SCHED flags, with the epochs and the whole-split passes)
AUG = {"aug_mirror_p": 0.5, "aug_speed_range": 0.15, "aug_truncate_p": 0.3}
CHANGED = {
    "denoiser": {"lr_schedule": "cosine", "early_stop_patience": 10, **AUG},
    "vlstm": {"lr_schedule": "cosine"},
    "coarse": {"lr_schedule": "cosine", "early_stop_patience": 3, "coarse_epochs": 12, "samples_per_epoch": 0,
               "coarse_mse_weight": 0.05, **AUG},
    "joint": {"lr_schedule": "cosine", "early_stop_patience": 2, "joint_epochs": 4, "samples_per_epoch": 0,
              "joint_samples_per_epoch": 0, "joint_mse_weight": 3.0, "joint_noise": "latin_hypercube",
              "joint_placement": "by_probability", "joint_jerk_weight": 1.0, **AUG},
    "refine": {"lr_schedule": "cosine", "early_stop_patience": 3, "refine_epochs": 12, "refine_samples_per_epoch": 30000,
               "refine_lr": 2e-4, **AUG},
}


def changed(train: TrainConfig) -> dict:
    base, got = EDGE_PRESET.train.to_flat(), train.to_flat()
    return {k: v for k, v in got.items() if v != base[k]}


def test_the_edge_recipe_is_the_stages_in_order_on_all_three_domains():
    assert [s.stage for s in EDGE.steps] == ["denoiser", "vlstm", "coarse", "joint", "refine"]
    assert all(s.data == ("data/metric", "data/commonroad", "data/mona") == ALL and s.repeats == () for s in EDGE.steps)
    assert [s.stage for s in US101_ONLY.steps] == ["coarse", "joint"]
    assert all(s.data == ("data/metric", "data/commonroad") == US101 for s in US101_ONLY.steps)
    assert sorted(RECIPES) == ["edge", "us101-only"] and EDGE.preset == US101_ONLY.preset == EDGE_PRESET


@pytest.mark.parametrize("stage", list(CHANGED))
def test_each_edge_stage_changes_exactly_the_makefiles_settings(stage):
    assert changed(EDGE.step(stage).train) == CHANGED[stage]
    assert EDGE.step(stage).model == ((("eps_basis", 8), ("eps_basis_kind", "dct")) if stage == "refine" else ())
    # the preset's values the recipe keeps (the Makefile's flags set them to these too)
    flat = EDGE.step(stage).train.to_flat()
    assert (flat["refine_sample_weight"], flat["joint_coarse_weight"], flat["joint_near_weight"]) == (0.1, 0.0, 0.0)
    assert (flat["denoiser_epochs"], flat["vlstm_epochs"], flat["samples_per_epoch"] if stage in ("denoiser", "vlstm")
            else 20000) == (60, 30, 20000)


def test_the_ablation_trains_the_edge_coarse_and_joint_settings():
    for stage in ("coarse", "joint"):
        assert US101_ONLY.step(stage).train == EDGE.step(stage).train


def test_a_step_refuses_what_it_cannot_train():
    with pytest.raises(ConfigError, match=r"step refine: model fields \['eps_basiz'\]; expected ModelConfig fields"):
        Step("refine", ALL, TrainConfig(), model=(("eps_basiz", 8),))
    with pytest.raises(ConfigError, match=r"step coarse: repeats of \['data/x'\]; expected directories of its data"):
        Step("coarse", US101, TrainConfig(), repeats=(("data/x", 2),))
    with pytest.raises(ConfigError, match=r"--stage refine: recipe us101-only has the stages \['coarse', 'joint'\]"):
        US101_ONLY.step("refine")


def test_the_parsers_stages_are_the_training_table():
    from c2ftp.training.cli import STAGES as TABLE
    assert tuple(TABLE) == STAGES


@pytest.mark.parametrize("argv,says", [
    (["--recipe", "edge", "--out", "r", "--data", "d"], "--recipe edge declares each stage's data and settings"),
    (["--recipe", "edge", "--out", "r", "--train-set", "coarse_lr=1"], "expected none of --train-set"),
    (["--recipe", "edge", "--out", "r", "--epochs", "2", "--preset", "reference"], "expected none of --epochs, --preset reference"),
    (["--recipe", "edge", "coarse", "--out", "r"], "expected --stage coarse for one stage of the recipe"),
    (["--stage", "coarse", "--data", "d", "--out", "r"], "--stage coarse goes with --recipe NAME"),
    (["--recipe", "big", "--out", "r"], "invalid choice: 'big'"),
])
def test_train_refuses_flags_that_do_not_go_with_a_recipe(argv, says, capsys):
    with pytest.raises(SystemExit) as e:
        build_parser().parse_args(["train", *argv])
    err = capsys.readouterr().err.strip()
    assert e.value.code == 2 and says in err and err.startswith("c2ftp train: error: ") and "\n" not in err


@pytest.fixture()
def recipe_run(tmp_path, monkeypatch):
    """The recipe's stages on synthetic splits (load_split by directory name), the training loop
    recorded instead of run; RUN_DIR holds an untrained coarse.pt / joint.pt / denoiser.pt."""
    from c2ftp.data.samples import SampleSet
    from c2ftp.training import checkpoint
    from c2ftp.training import cli as tcli
    from tests.test_stages import split

    sets = {(d, sp): SampleSet(**split(n, i)) for i, d in enumerate(ALL) for sp, n in (("train", 12 + i), ("val", 6))}
    monkeypatch.setattr(tcli, "load_split", lambda dirs, sp: SampleSet.concat([sets[(str(d), sp)] for d in dirs]))
    calls = []
    monkeypatch.setattr(tcli, "fit", lambda **kw: calls.append(kw))
    run = checkpoint.save_untrained_run(tmp_path / "run", EDGE_PRESET)
    shutil.copy(run / "coarse.pt", run / "joint.pt")
    return run, calls


def test_train_recipe_hands_each_stage_its_settings(recipe_run):
    from c2ftp.data.augment import Augment
    run, calls = recipe_run
    assert main(["train", "--recipe", "edge", "--out", str(run), "--quiet", "--seed", "3", "--resume"]) == 0
    by = {kw["stage"]: kw for kw in calls}
    assert [kw["stage"] for kw in calls] == ["denoiser", "vlstm", "coarse", "joint", "refine"]
    # epochs, lr, samples per epoch (0: the whole split), patience
    assert {s: (kw["epochs"], kw["lr"], kw["samples_per_epoch"], kw["patience"]) for s, kw in by.items()} == {
        "denoiser": (60, 1e-3, 20000, 10), "vlstm": (30, 1e-3, 20000, 0), "coarse": (12, 1e-3, 0, 3),
        "joint": (4, 5e-4, 0, 2), "refine": (12, 2e-4, 30000, 3)}
    for s, kw in by.items():
        assert kw["lr_schedule"] == "cosine" and (kw["seed"], kw["resume"], kw["quiet"], kw["run_dir"]) == (3, True, True, run)
        assert kw["augment"] == (Augment() if s == "vlstm" else Augment(0.5, 0.15, 0.3))
        assert [d["dir"] for d in kw["payload"]["data"]] == list(ALL) and len(kw["train"]) == 12 + 13 + 14
    assert by["coarse"]["objective"].mse_weight == 0.05
    j = by["joint"]["objective"]
    assert (j.mse_weight, j.noise, j.placement, j.jerk_weight, j.near_weight, j.coarse_weight) == (
        3.0, "latin_hypercube", "by_probability", 1.0, 0.0, 0.0)
    r = by["refine"]["objective"]
    assert (r.sample_weight, r.seed, r.denoiser.cfg.eps_basis, r.denoiser.cfg.eps_basis_kind) == (0.1, 3, 8, "dct")
    assert by["refine"]["payload"]["preset"]["model"]["eps_basis"] == 8
    assert by["coarse"]["payload"]["preset"]["train"] == EDGE.step("coarse").train.to_flat()


def test_train_recipe_stage_runs_that_stage_alone(recipe_run):
    run, calls = recipe_run
    assert main(["train", "--recipe", "us101-only", "--out", str(run), "--quiet", "--stage", "joint"]) == 0
    assert [kw["stage"] for kw in calls] == ["joint"]
    assert [d["dir"] for d in calls[0]["payload"]["data"]] == list(US101)
    assert main(["train", "--recipe", "us101-only", "--out", str(run), "--quiet", "--stage", "refine"]) == 2


def test_make_train_edge_runs_the_recipe_stage_by_stage():
    if not shutil.which("make"):
        pytest.skip("no make")
    out = {}
    for target in ("train-edge", "train-ablation"):
        lines = subprocess.run(["make", "-n", target], cwd=ROOT, capture_output=True, text=True, check=True).stdout
        out[target] = [ln.split("c2ftp train ", 1)[1] for ln in lines.splitlines() if "c2ftp train " in ln]
    edge = "--recipe edge --out models/edge --resume --quiet --stage"
    assert out["train-edge"] == [f"{edge} {s}" for s in ("denoiser", "vlstm", "coarse", "joint", "refine")]
    abl = "--recipe us101-only --out runs/edge-us101-only --resume --quiet --stage"
    assert out["train-ablation"][-2:] == [f"{abl} coarse", f"{abl} joint"]
    # no training setting is written twice: the Makefile names none of them
    make = (ROOT / "Makefile").read_text()
    assert not any(flag in make for flag in ("--train-set", "--model-set", "--epochs", "--max-train-samples", "--repeat"))


def test_the_recipe_refuses_an_unknown_name():
    from c2ftp.training.recipes import get_recipe
    with pytest.raises(ConfigError, match=r"recipe 'big'; expected one of \['edge', 'us101-only'\]"):
        get_recipe("big")
    assert np.isclose(get_recipe("edge").step("refine").train.refine.lr, 2e-4)
