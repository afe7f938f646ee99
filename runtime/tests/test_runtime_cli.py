"""`c2ftp-runtime` in-process (c2ftp_runtime/cli.py): the argument types at their bounds with
the messages they give, bench()'s rows and what it hands the Predictor, bench's table and
JSON, predict's formats and refusals, and one-line errors. Torch-free."""
from __future__ import annotations

import argparse
import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from c2ftp_runtime import DEFAULT_BUNDLE, InputError, load_manifest
from c2ftp_runtime import cli
from c2ftp_runtime.synthetic import scene_inputs


@pytest.mark.parametrize("fn,text,want", [(cli.positive_int, "3", 3), (cli.nonneg_int, "0", 0),
                                          (cli.positive_float, "0.25", 0.25), (cli.int_list, "0,32,64", [0, 32, 64]),
                                          (cli.positive_int_list, "1,2", [1, 2])])
def test_argument_types_accept(fn, text, want):
    assert fn(text) == want


@pytest.mark.parametrize("fn,text,match", [
    (cli.positive_int, "0", r"^0; expected an integer >= 1$"), (cli.positive_int, "x", r"^'x' is not an integer; expected >= 1$"),
    (cli.nonneg_int, "-1", r"^-1; expected an integer >= 0$"), (cli.positive_float, "0", r"^0.0; expected a finite number > 0$"),
    (cli.positive_float, "inf", "inf; expected a finite"), (cli.positive_float, "nan", "nan; expected a finite"),
    (cli.positive_float, "-2", "-2.0; expected"), (cli.positive_float, "a", r"^'a' is not a number; expected > 0$"),
    (cli.int_list, "1,x", r"^'1,x'; expected comma-separated integers such as 1,32,64$"),
    (cli.int_list, "1,-2", r"^'1,-2'; expected integers >= 0$"), (cli.positive_int_list, "0,4", r"^'0,4'; expected integers >= 1$")])
def test_argument_types_refuse_naming_the_value(fn, text, match):
    with pytest.raises(argparse.ArgumentTypeError, match=match):
        fn(text)


def test_bench_rows_and_what_it_gives_the_predictor(monkeypatch):
    seen, made = [], []
    real = cli.__dict__.get("Predictor")
    from c2ftp_runtime import predictor as pred_mod

    class Spy(pred_mod.Predictor):
        def __init__(self, bundle, **kw):
            seen.append(kw)
            super().__init__(bundle, **kw)

    import c2ftp_runtime.synthetic as syn
    orig = syn.scene_inputs

    def spy_inputs(n, seed=0, **kw):
        made.append((n, seed))
        return orig(n, seed=seed, **kw)
    monkeypatch.setattr(pred_mod, "Predictor", Spy)
    monkeypatch.setattr(syn, "scene_inputs", spy_inputs)
    rows = cli.bench(DEFAULT_BUNDLE, [1, 3], [1, 2], calls=2, threads=1, providers=["CPUExecutionProvider"])
    assert real is None  # the module imports the Predictor where it uses it
    assert made == [(3, 0)]  # synthetic scenes of the largest size, seed 0
    assert seen == [dict(steps=1, threads=1, providers=["CPUExecutionProvider"]),
                    dict(steps=2, threads=1, providers=["CPUExecutionProvider"])]
    assert [(r["tau"], r["targets"]) for r in rows] == [(1, 1), (1, 3), (2, 1), (2, 3)]
    for r in rows:
        assert r["threads"] == 1 and r["calls"] == 2 and 0 < r["p50_ms"] <= r["p90_ms"]
        assert r["per_target_ms"] == pytest.approx(r["p50_ms"] / r["targets"])


def test_bench_refuses_more_targets_than_the_inputs_hold():
    with pytest.raises(InputError, match=r"^targets up to 5; the inputs hold 3$"):
        cli.bench(DEFAULT_BUNDLE, [1, 5], [1], calls=1, inputs=scene_inputs(3))


def test_bench_command_table_and_json(tmp_path, capsys):
    h, nb, m = scene_inputs(4, seed=2)
    np.savez(tmp_path / "in.npz", hist=h, nbrs=nb, nbrs_mask=m)
    rc = cli.main(["bench", "--targets", "1,4", "--calls", "1", "--inputs", str(tmp_path / "in.npz"),
                   "--json", str(tmp_path / "b.json")])
    out = capsys.readouterr().out.splitlines()
    taus = sorted(load_manifest(DEFAULT_BUNDLE).diffusion.schedules)
    assert rc == 0 and out[0].startswith(f"bundle {DEFAULT_BUNDLE}; threads 1,2; core ")
    assert out[0].endswith(f"inputs {tmp_path / 'in.npz'}; median of 1 calls")
    assert out[1] == "| tau | threads | targets | p50 ms | p90 ms | per target ms | coarse | context | estimator | numpy |"
    assert [line.split(" | ")[0:3] for line in out[3:]] == [[f"| {t}", str(th), str(b)] for t in taus for th in (1, 2)
                                                             for b in (1, 4)]
    j = json.loads((tmp_path / "b.json").read_text())
    assert j["bundle"] == str(DEFAULT_BUNDLE) and [(r["tau"], r["threads"], r["targets"]) for r in j["rows"]] == \
        [(t, th, b) for t in taus for th in (1, 2) for b in (1, 4)]
    for r in j["rows"]:  # where the time goes: the parts add up to the call
        assert set(r["split_ms"]) == {"coarse", "context", "estimator", "numpy"} and min(r["split_ms"].values()) >= 0
        assert sum(r["split_ms"].values()) <= r["p90_ms"] * 1.5


@pytest.mark.parametrize("suffix,fmt", [(".json", "json"), (".csv", "csv"), (".out", "npz")])
def test_predict_format_from_the_suffix(tmp_path, suffix, fmt, capsys):
    h, nb, m = scene_inputs(2, seed=1)
    np.savez(tmp_path / "in.npz", hist=h, nbrs=nb, nbrs_mask=m)
    out = tmp_path / f"p{suffix}"
    assert cli.main(["predict", "--input", str(tmp_path / "in.npz"), "--out", str(out), "--steps", "3", "--k", "4"]) == 0
    assert f"({fmt}): trajectories [2, 4, 25, 2] (m, target frame), tau 3, K 4" in capsys.readouterr().err
    if fmt == "json":
        assert len(json.loads(out.read_text())["targets"]) == 2
    elif fmt == "csv":
        assert out.read_text().startswith("target,sample,step,t_s,x_m,y_m\n")
    else:
        with np.load(out) as z:
            assert z["trajectories"].shape == (2, 4, 25, 2)


@pytest.mark.parametrize("make,match", [
    (lambda d: d / "none.npz", r"none\.npz: input not found; expected a \.npz of prepared samples or a track \.csv"),
    (lambda d: (d / "x.txt").write_text("a") and d / "x.txt", r"x\.txt: suffix '\.txt'; expected \.npz"),
    (lambda d: (np.savez(d / "h.npz", hist=np.zeros((1, 16, 2))), d / "h.npz")[1],
     r"h\.npz: missing arrays \['nbrs', 'nbrs_mask'\]; expected hist, nbrs, nbrs_mask"),
    (lambda d: ((d / "bad.npz").write_bytes(b"not a zip"), d / "bad.npz")[1], r"bad\.npz: not a readable \.npz \(")])
def test_predict_refusals_are_one_line_and_exit_2(tmp_path, capsys, make, match):
    f = make(tmp_path)
    assert cli.main(["predict", "--input", str(f), "--out", str(tmp_path / "o.json")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("c2ftp-runtime predict: error: ") and err.count("\n") == 1
    import re
    assert re.search(match, err) and not (tmp_path / "o.json").exists()


def test_no_command_prints_help_and_an_os_error_is_one_line(tmp_path, capsys):
    assert cli.main([]) == 0 and "COMMAND" in capsys.readouterr().out
    text = tmp_path / "samples.npz"
    text.write_text("not an npz")  # was a traceback: np.load's ValueError escaped bench
    assert cli.main(["bench", "--targets", "1", "--calls", "1", "--inputs", str(text)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("c2ftp-runtime bench: error: ") and "samples.npz: not a readable .npz (" in err
    assert cli.main(["bench", "--targets", "1", "--calls", "1", "--inputs", str(tmp_path / "none.npz")]) == 2
    assert "none.npz: not a readable .npz" in capsys.readouterr().err


class StandIn:
    """A Predictor that records what it is built with and the targets of each call."""
    made, calls, bundles = [], [], []

    def __init__(self, bundle, **kw):
        StandIn.made.append(kw)
        StandIn.bundles.append(Path(bundle))

    def predict(self, h, nb, m):
        StandIn.calls.append((h.copy(), nb.shape[0], m.shape[0]))


@pytest.fixture()
def stand_in(monkeypatch):
    """The Predictor replaced by StandIn, and a clock whose k-th timed call lasts k ms."""
    from c2ftp_runtime import predictor as pred_mod
    StandIn.made, StandIn.calls, StandIn.bundles = [], [], []
    monkeypatch.setattr(pred_mod, "Predictor", StandIn)
    ticks = iter(np.cumsum([v for k in range(1, 100) for v in (0.5, k * 1e-3)]))
    monkeypatch.setattr(cli.time, "perf_counter", lambda: float(next(ticks)))
    return StandIn


def test_bench_times_each_call_in_ms_after_three_untimed_ones(stand_in):
    """Timed calls of 1, 2, 3, 4, 5 ms (the clock above): p50 3 ms, p90 4.6 ms (linear
    interpolation at 0.9 x 4 = 3.6 between 4 and 5), per target p50 / 2; before them three
    warm-up calls; the default is one thread."""
    rows = cli.bench(DEFAULT_BUNDLE, [2], [3], calls=5, inputs=scene_inputs(2))
    assert rows == [{"tau": 3, "targets": 2, "threads": 1, "calls": 5, "p50_ms": pytest.approx(3.0),
                     "p90_ms": pytest.approx(4.6), "per_target_ms": pytest.approx(1.5)}]
    assert stand_in.made == [dict(steps=3, threads=1, providers=None)]
    assert len(stand_in.calls) == 3 + 5 and all(c[1:] == (2, 2) for c in stand_in.calls)


def test_bench_command_hands_its_threads_and_inputs_to_bench(stand_in, tmp_path, capsys):
    h, nb, m = scene_inputs(3, seed=5)
    np.savez(tmp_path / "in.npz", hist=h, nbrs=nb, nbrs_mask=m)
    assert cli.main(["bench", "--targets", "3", "--taus", "2", "--calls", "1", "--threads", "2",
                     "--inputs", str(tmp_path / "in.npz")]) == 0
    assert stand_in.made == [dict(steps=2, threads=2, providers=None)]
    assert all(np.array_equal(c[0], h) for c in stand_in.calls)
    assert cli.main(["bench", "--targets", "1", "--taus", "2", "--calls", "1"]) == 0
    out = capsys.readouterr().out.splitlines()  # the header, then the table: one row per default thread count
    assert out[-5].endswith("; synthetic scenes; median of 1 calls") and "threads 1,2;" in out[-5]
    assert [r.split(" | ")[1] for r in out[-2:]] == ["1", "2"]


def test_a_bad_argument_exits_2_with_one_line(capsys):
    with pytest.raises(SystemExit) as e:
        cli.main(["bench", "--calls", "0"])
    assert e.value.code == 2
    assert capsys.readouterr().err == "c2ftp-runtime bench: error: argument --calls: 0; expected an integer >= 1\n"


def parsed(*argv) -> dict:
    a = vars(cli.build_parser().parse_args(list(argv)))
    a.pop("func")
    return a


def test_every_command_documented_defaults():
    assert parsed("predict", "--input", "i.npz", "--out", "o.json") == {
        "command": "predict", "bundle": None, "input": "i.npz", "out": "o.json", "steps": None, "k": None, "seed": 0,
        "threads": None, "format": None, "providers": None, "no_plausibility": False}
    assert parsed("inspect") == {"command": "inspect", "bundle": None, "json": False}
    assert parsed("inspect", "b", "--json") == {"command": "inspect", "bundle": "b", "json": True}
    assert parsed("bench") == {"command": "bench", "bundle": None, "targets": [1, 32, 64], "taus": None, "calls": 50,
                               "threads": [1, 2], "inputs": None, "providers": None, "json": None}
    assert parsed("bench", "--taus", "3,10", "--threads", "2")["taus"] == [3, 10]


@pytest.mark.parametrize("argv", [["bench", "--taus", "0"], ["bench", "--threads", "0"], ["bench", "--targets", "0"],
                                  ["predict", "--input", "i", "--out", "o", "--seed", "-1"],
                                  ["predict", "--input", "i", "--out", "o", "--threads", "0"]])
def test_values_out_of_range_exit_2(argv, capsys):
    with pytest.raises(SystemExit) as e:
        cli.build_parser().parse_args(argv)
    assert e.value.code == 2 and capsys.readouterr().err.startswith(f"c2ftp-runtime {argv[0]}: error: argument ")


def test_the_program_every_command_and_every_option_say_what_they_are():
    """--help is the integrator's manual: a description, and a help line for every command and
    option."""
    p = cli.build_parser()
    assert p.description
    (sub,) = [a for a in p._actions if isinstance(a, argparse._SubParsersAction)]
    assert sorted(sub.choices) == ["bench", "inspect", "predict"]
    assert sorted(c.dest for c in sub._choices_actions if c.help) == ["bench", "inspect", "predict"]
    for name, sp in sub.choices.items():
        undocumented = [a.dest for a in sp._actions if not a.help and a.dest != "help"]
        assert undocumented == [], name


def test_inspect_prints_its_report_and_exits_3_when_the_bundle_is_broken(tmp_path, capsys):
    assert cli.main(["inspect", "--json"]) == 0
    out = capsys.readouterr().out
    assert out.startswith('{\n "') and out.endswith("}\n")  # indented by one space
    assert json.loads(out)["ok"] is True
    broken = tmp_path / "b"
    shutil.copytree(DEFAULT_BUNDLE, broken)
    (broken / "estimator.onnx").unlink()
    assert cli.main(["inspect", str(broken)]) == 3
    assert "estimator" in capsys.readouterr().out


def test_predict_hands_its_options_to_the_predictor(monkeypatch, tmp_path):
    from c2ftp_runtime import predictor as pred_mod
    made = []

    class Spy(pred_mod.Predictor):
        def __init__(self, bundle, **kw):
            made.append((Path(bundle), kw))
            super().__init__(bundle, **kw)
    monkeypatch.setattr(pred_mod, "Predictor", Spy)
    copy = tmp_path / "bundle"
    shutil.copytree(DEFAULT_BUNDLE, copy)
    h, nb, m = scene_inputs(2, seed=1)
    np.savez(tmp_path / "in.npz", hist=h, nbrs=nb, nbrs_mask=m)
    assert cli.main(["predict", "--bundle", str(copy), "--input", str(tmp_path / "in.npz"), "--out", str(tmp_path / "o.npz"),
                     "--steps", "3", "--k", "4", "--seed", "7", "--threads", "2", "--providers", "CPUExecutionProvider",
                     "--no-plausibility"]) == 0
    assert made == [(copy, dict(steps=3, k=4, seed=7, threads=2, plausibility=False, providers=["CPUExecutionProvider"]))]


def test_bench_command_runs_the_bundle_and_providers_it_is_given(stand_in, tmp_path):
    elsewhere = tmp_path / "elsewhere"  # taus given: bench reads no manifest, the stand-in loads nothing
    assert cli.main(["bench", "--bundle", str(elsewhere), "--targets", "1", "--taus", "3", "--calls", "1",
                     "--providers", "CPUExecutionProvider"]) == 0
    assert stand_in.bundles == [elsewhere] * 2  # one Predictor per default thread count (1, 2)
    assert stand_in.made == [dict(steps=3, threads=th, providers=["CPUExecutionProvider"]) for th in (1, 2)]


def test_providers_are_comma_separated():
    assert cli._providers("CPUExecutionProvider,XnnpackExecutionProvider") == ["CPUExecutionProvider",
                                                                             "XnnpackExecutionProvider"]
    assert cli._providers(None) is None and cli._providers("") is None


def test_predict_from_a_track_csv_hands_every_column_to_predict_tracks(monkeypatch, tmp_path):
    """Two vehicles 3 s at 10 Hz with lane and heading columns: predict_tracks gets the file's
    ids, times, x, y, lanes and headings, each in its place."""
    from c2ftp_runtime import predictor as pred_mod
    from c2ftp_runtime.io import read_tracks_csv
    got = []
    real = pred_mod.Predictor.predict_tracks

    def spy(self, vehicle_id, t_s, x_m, y_m, lane=None, heading_rad=None, **kw):
        got.append((vehicle_id, t_s, x_m, y_m, lane, heading_rad))
        return real(self, vehicle_id, t_s, x_m, y_m, lane, heading_rad=heading_rad, **kw)
    monkeypatch.setattr(pred_mod.Predictor, "predict_tracks", spy)
    rows = ["vehicle_id,t_s,x_m,y_m,lane,heading_rad"]
    for v, x0, lane in ((1, 0.0, 2), (2, 3.5, 3)):
        for i in range(31):
            rows.append(f"{v},{i / 10:.1f},{x0 + 0.01 * i:.3f},{1.5 * i:.3f},{lane},{1.55 + 0.001 * v:.4f}")
    (tmp_path / "t.csv").write_text("\n".join(rows) + "\n")
    assert cli.main(["predict", "--input", str(tmp_path / "t.csv"), "--out", str(tmp_path / "o.json")]) == 0
    want = read_tracks_csv(tmp_path / "t.csv")
    (call,) = got
    for a, b in zip(call, (want.vehicle_id, want.t_s, want.x_m, want.y_m, want.lane, want.heading_rad)):
        np.testing.assert_array_equal(a, b)
    assert len(json.loads((tmp_path / "o.json").read_text())["targets"]) == 2
