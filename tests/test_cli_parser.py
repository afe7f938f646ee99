"""The `c2ftp` command line: every subcommand's documented defaults and value checks, and the
replay command's hand-over to `replay` (recorded, so no recording is played)."""
from __future__ import annotations

import json

import pytest

from c2ftp.cli import build_parser, main


def parsed(*argv) -> dict:
    a = vars(build_parser().parse_args(list(argv)))
    a.pop("func")
    return a


def test_prepare_and_train_defaults():
    assert parsed("prepare", "--source", "highd", "a.csv", "--out", "o") == {
        "command": "prepare", "source": "highd", "paths": ["a.csv"], "out": "o", "split": "by-vehicle", "quiet": False}
    assert parsed("train", "coarse", "--data", "d1", "d2", "--out", "r") == {
        "command": "train", "stage": "coarse", "recipe": None, "recipe_stage": None, "data": ["d1", "d2"], "preset": "edge",
        "out": "r", "init": None,
        "epochs": None, "batch_size": None, "max_train_samples": None, "seed": 0, "resume": False, "device": None,
        "quiet": False, "model_set": None, "train_set": None, "repeat": None}
    a = parsed("train", "wta", "--data", "d", "--out", "r", "--epochs", "3", "--batch-size", "8", "--max-train-samples", "0",
               "--seed", "4", "--train-set", "a=1", "--train-set", "b=2", "--model-set", "k=5")
    assert (a["epochs"], a["batch_size"], a["max_train_samples"], a["seed"]) == (3, 8, 0, 4)
    assert a["train_set"] == ["a=1", "b=2"] and a["model_set"] == ["k=5"]


def test_evaluate_export_bench_replay_demo_inspect_defaults():
    e = parsed("evaluate", "--bundle", "b", "--data", "x.npz")
    assert e == {"command": "evaluate", "checkpoint": None, "bundle": "b", "data": ["x.npz"], "source": None, "paths": [],
                 "steps": None, "k": None, "seed": 0, "json": None, "plot": None, "vlstm": None, "wta": None,
                 "placement": None, "noise": None, "threads": None, "split": "test", "no_plausibility": False,
                 "lane_paths": None, "seeds": None, "grid_val": None}
    assert parsed("evaluate", "--bundle", "b", "--data", "x.npz", "--lane-paths", "scenes")["lane_paths"] == "scenes"
    assert parsed("evaluate", "--checkpoint", "r", "--seeds", "0,1,2")["seeds"] == [0, 1, 2]
    assert parsed("export", "--checkpoint", "r", "--out", "o") == {
        "command": "export", "checkpoint": "r", "out": "o", "check": False, "metrics": None, "data": None,
        "placement": "top_mode", "noise": "independent", "roads": "highway"}
    assert parsed("bench", "--json", "j") == {
        "command": "bench", "bundle": None, "checkpoint": None, "json": "j", "plot": None, "quick": False, "calls": 100,
        "max_seconds": 120.0, "edge_only": False, "baseline": None, "batches": None, "inputs": None, "markdown": None,
        "providers": None, "block": None}
    assert parsed("bench", "--json", "j", "--batches", "1,32")["batches"] == [1, 32]
    assert parsed("replay", "--source", "ngsim", "t.txt") == {
        "command": "replay", "source": "ngsim", "paths": ["t.txt"], "recording": None, "bundle": None, "steps": None,
        "threads": 1, "rate_hz": 10.0, "jitter_ms": 0.0, "dropout": 0.0, "cadence_hz": 10.0, "duration_s": 60.0,
        "seed": 0, "json": None, "video": None, "quiet": False, "budget_ms": None, "ego_id": None, "lane_paths": False}
    assert parsed("demo") == {"command": "demo", "bundle": None, "out": "demo_out", "repeats": 20}
    assert parsed("inspect") == {"command": "inspect", "bundle": None, "json": False}


@pytest.mark.parametrize("argv", [
    ["train", "coarse", "--data", "d", "--out", "r", "--epochs", "0"],
    ["train", "coarse", "--data", "d", "--out", "r", "--batch-size", "0"],
    ["train", "coarse", "--data", "d", "--out", "r", "--max-train-samples", "-1"],
    ["train", "coarse", "--data", "d", "--out", "r", "--seed", "-1"],
    ["evaluate", "--bundle", "b", "--steps", "0"], ["evaluate", "--bundle", "b", "--k", "0"],
    ["evaluate", "--bundle", "b", "--threads", "0"], ["evaluate", "--bundle", "b", "--seed", "-2"],
    ["evaluate", "--bundle", "b", "--checkpoint", "r"],  # one of the two
    ["bench", "--json", "j", "--calls", "0"], ["bench", "--json", "j", "--max-seconds", "0"],
    ["bench", "--json", "j", "--batches", "1,0"], ["bench", "--json", "j", "--block", "0"],
    ["replay", "--source", "ngsim", "t", "--threads", "0"], ["replay", "--source", "ngsim", "t", "--rate-hz", "0"],
    ["replay", "--source", "ngsim", "t", "--cadence-hz", "0"], ["replay", "--source", "ngsim", "t", "--duration-s", "0"],
    ["replay", "--source", "ngsim", "t", "--steps", "0"], ["replay", "--source", "ngsim", "t", "--seed", "-1"],
    ["demo", "--repeats", "0"],
])
def test_values_out_of_range_end_in_one_line_and_exit_2(argv, capsys):
    with pytest.raises(SystemExit) as e:
        build_parser().parse_args(argv)
    assert e.value.code == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("c2ftp ") and "\n" not in err


def test_replay_hands_every_option_to_replay_and_writes_its_report(monkeypatch, tmp_path, capsys):
    import c2ftp.data.prepare as prep
    import c2ftp.replay as rp
    got = {}
    rep = {"recording": "r", "ticks": 3, "tick_ms": {"p50": 1.0}, "tick_ms_by_objects": {}, "tick_ms_by_size": {"1-8": {}},
           "objects_per_tick": {}, "rss_mb": {}, "status_counts": {}, "accuracy_5s": {}, "budget": {"held": 1.0}, "extra": 7}

    def fake_replay(tracks, predictor, **kw):
        got.update(tracks=tracks, steps=predictor.steps, **kw)
        return rep
    monkeypatch.setattr(rp, "replay", fake_replay)
    monkeypatch.setattr(prep, "read_tracks", lambda source, paths, show_progress: ("tracks", source, paths, show_progress))
    out = tmp_path / "r.json"
    assert main(["replay", "--source", "commonroad", "s.xml", "--recording", "r", "--steps", "3", "--rate-hz", "20",
                 "--jitter-ms", "5", "--dropout", "0.1", "--cadence-hz", "5", "--duration-s", "9", "--seed", "2",
                 "--json", str(out), "--video", str(tmp_path / "v.gif"), "--quiet", "--budget-ms", "30", "--ego-id", "4"]) == 0
    assert got["tracks"] == ("tracks", "commonroad", ["s.xml"], False) and got["steps"] == 3
    assert {k: got[k] for k in ("recording", "rate_hz", "jitter_ms", "dropout", "cadence_hz", "duration_s", "seed",
                                "video", "show", "budget_ms", "ego_id")} == {
        "recording": "r", "rate_hz": 20.0, "jitter_ms": 5.0, "dropout": 0.1, "cadence_hz": 5.0, "duration_s": 9.0,
        "seed": 2, "video": str(tmp_path / "v.gif"), "show": False, "budget_ms": 30.0, "ego_id": 4}
    assert callable(got["road"])  # a CommonRoad scene with a video: its map
    printed = json.loads(capsys.readouterr().out)
    assert "extra" not in printed and printed["ticks"] == 3 and printed["tick_ms_by_size"] == {"1-8": {}}
    assert printed["budget"] == {"held": 1.0}
    assert json.loads(out.read_text()) == rep
    got.clear()
    assert main(["replay", "--source", "ngsim", "t.txt", "--video", str(tmp_path / "v.gif")]) == 0
    assert got["road"] is None and got["show"] is True and got["steps"] == 5  # the bundle's default tau
    assert got["lanes"] is None
    got.clear()
    assert main(["replay", "--source", "commonroad", "s.xml", "--lane-paths"]) == 0
    assert callable(got["lanes"])  # the scene's LaneMap, by recording
    with pytest.raises(SystemExit, match="--lane-paths reads the scene's lanelets: expected --source commonroad"):
        main(["replay", "--source", "ngsim", "t.txt", "--lane-paths"])


def test_sources_are_the_readers_prepare_has():
    from c2ftp.cli import SOURCES
    from c2ftp.data.prepare import READERS
    assert SOURCES == tuple(READERS) == ("ngsim", "ngsim-metric", "commonroad", "highd", "interaction")


def test_top_level_help_names_the_commands_and_what_each_does(capsys):
    with pytest.raises(SystemExit) as e:
        build_parser().parse_args(["--help"])
    assert e.value.code == 0
    out = capsys.readouterr().out
    assert out.startswith("usage: c2ftp [-h] COMMAND ...") and "C2F-TP Edge: coarse-to-fine diffusion" in out
    for cmd, says in (("prepare", "recordings -> train/val/test sample sets"), ("train", "train a stage"),
                      ("evaluate", "metrics on a test split"), ("export", "checkpoint -> ONNX bundle"),
                      ("predict", "predict from a prepared .npz"), ("bench", "latency at scene scale"),
                      ("inspect", "what a bundle holds"), ("replay", "a real recording played"),
                      ("demo", "the shipped bundle on the shipped NGSIM sample")):
        assert any(line.split()[:1] == [cmd] and says in line for line in out.splitlines()), cmd


@pytest.mark.parametrize("argv,missing", [
    (["prepare", "x", "--out", "o"], "--source"), (["prepare", "--source", "ngsim", "x"], "--out"),
    (["prepare", "--source", "ngsim", "--out", "o"], "paths"),
    (["train", "coarse", "--out", "r"], "--data"), (["train", "coarse", "--data", "d"], "--out"),
    (["train", "--data", "d", "--out", "r"], "stage"),
    (["evaluate", "--data", "x"], "one of the arguments --checkpoint --bundle is required"),
    (["export", "--out", "b"], "--checkpoint"), (["export", "--checkpoint", "c"], "--out"),
    (["bench"], "--json"), (["replay", "x"], "--source"), (["replay", "--source", "ngsim"], "paths"),
])
def test_required_arguments_are_refused_when_missing(argv, missing, capsys):
    with pytest.raises(SystemExit) as e:
        build_parser().parse_args(argv)
    err = capsys.readouterr().err.strip()
    assert e.value.code == 2 and missing in err and "\n" not in err  # one line from every subcommand


@pytest.mark.parametrize("argv,allowed", [
    (["prepare", "--source", "lyft", "x", "--out", "o"], "'ngsim', 'ngsim-metric', 'commonroad', 'highd', 'interaction'"),
    (["prepare", "--source", "ngsim", "x", "--out", "o", "--split", "random"], "'by-vehicle', 'all'"),
    (["train", "lstm", "--data", "d", "--out", "r"], "'coarse', 'denoiser', 'joint', 'refine', 'vlstm', 'wta'"),
    (["train", "coarse", "--data", "d", "--out", "r", "--preset", "big"], "'edge', 'reference'"),
    (["evaluate", "--bundle", "b", "--source", "lyft"], "'ngsim', 'ngsim-metric', 'commonroad', 'highd', 'interaction'"),
    (["evaluate", "--bundle", "b", "--placement", "best"], "'top_mode', 'by_probability'"),
    (["evaluate", "--bundle", "b", "--noise", "sobol"], "'independent', 'latin_hypercube'"),
    (["evaluate", "--bundle", "b", "--split", "dev"], "'test', 'all', 'train', 'val'"),
    (["export", "--checkpoint", "c", "--out", "o", "--placement", "best"], "'top_mode', 'by_probability'"),
    (["export", "--checkpoint", "c", "--out", "o", "--noise", "sobol"], "'independent', 'latin_hypercube'"),
    (["replay", "--source", "lyft", "x"], "'ngsim', 'ngsim-metric', 'commonroad', 'highd', 'interaction'"),
])
def test_a_value_outside_the_choices_is_refused_naming_them(argv, allowed, capsys):
    with pytest.raises(SystemExit) as e:
        build_parser().parse_args(argv)
    err = capsys.readouterr().err.strip()
    assert e.value.code == 2 and "invalid choice" in err and f"(choose from {allowed})" in err and "\n" not in err


def test_every_option_of_every_command_has_a_help_line():
    """`c2ftp COMMAND --help` explains each argument: none is listed bare (the predict
    command's options are the runtime's, whose own test asks the same of them)."""
    import argparse
    (sub,) = [a for a in build_parser()._actions if isinstance(a, argparse._SubParsersAction)]
    assert sorted(sub.choices) == ["bench", "calibrate", "demo", "evaluate", "export", "inspect", "predict", "prepare",
                                   "replay", "train"]
    for name, sp in sub.choices.items():
        undocumented = [a.dest for a in sp._actions if not a.help and a.dest != "help"]
        assert undocumented == [], name


def test_train_help_shows_the_form_of_its_key_value_options(capsys):
    with pytest.raises(SystemExit):
        build_parser().parse_args(["train", "--help"])
    out = capsys.readouterr().out
    assert "--repeat DIR=N" in out and "--model-set KEY=VALUE" in out and "--train-set KEY=VALUE" in out


def test_repeatable_train_options_collect_every_value():
    a = build_parser().parse_args(["train", "coarse", "--data", "d1", "d2", "--out", "r", "--repeat", "d1=2", "--repeat", "d2=3",
                                   "--model-set", "k=4", "--model-set", "eta=0.5", "--train-set", "lr_schedule=cosine"])
    assert a.repeat == ["d1=2", "d2=3"] and a.model_set == ["k=4", "eta=0.5"] and a.train_set == ["lr_schedule=cosine"]
