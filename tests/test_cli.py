"""End-to-end commands: evaluate JSON shape, predict on .npz and .csv, export --check."""
from __future__ import annotations

import json

import numpy as np
import pytest

from c2ftp.cli import main

from .conftest import ROOT


@pytest.fixture(scope="module")
def test_npz(tmp_path_factory, metric_samples):
    p = tmp_path_factory.mktemp("npz") / "test.npz"
    s = metric_samples.subset(np.arange(0, len(metric_samples), 97)[:60])
    np.savez(p, **s.arrays())
    return p


def check_report_shape(rep, n, steps, k, with_vlstm):
    assert rep["n_samples"] == n and rep["steps"] == steps and rep["k"] == k
    want = {"c2ftp": {"minADE", "minFDE"}, "c2ftp_coarse": {"rmse", "rmse_mixture", "minADE", "minFDE", "nll"},
            "cv_grid": {"minADE", "minFDE"}, "ctra_grid": {"minADE", "minFDE"}, "cv": {"rmse", "minADE", "minFDE"}}
    if with_vlstm:
        want["vlstm"] = {"rmse", "minADE", "minFDE"}
    assert {k: set(v) for k, v in rep["models"].items()} == want
    for mets in rep["models"].values():
        for met, vals in mets.items():
            assert len(vals) == 5 and all(np.isfinite(vals)) and (met == "nll" or all(v >= 0 for v in vals))
    acc = rep["maneuver_accuracy"]
    assert all(0.0 <= acc[key] <= 1.0 for key in ("lat", "lon", "mode"))
    cv = rep["models"]["cv"]
    assert cv["minADE"][-1] < cv["minFDE"][-1]
    assert set(rep["miss_rate_2m"]) == {"c2ftp", "c2ftp_coarse", "cv_grid", "ctra_grid"}
    assert all(0.0 <= v <= 1.0 for v in rep["miss_rate_2m"].values()) and rep["cv_grid"]["spec"]["k"] == 20
    assert rep["ctra_grid"]["spec"]["k"] == 20 and sum(rep["by_motion_class"]["counts"].values()) == n
    assert set(rep["by_motion_class"]["models"]) == set(want)


def test_evaluate_bundle_and_checkpoint_agree(tiny_bundle, test_npz, tmp_path, capsys):
    run, bundle = tiny_bundle
    assert main(["evaluate", "--bundle", str(bundle), "--data", str(test_npz), "--steps", "3",
                 "--json", str(tmp_path / "b.json"), "--plot", str(tmp_path / "b.png")]) == 0
    assert "| c2ftp | minADE |" in capsys.readouterr().out
    rb = json.loads((tmp_path / "b.json").read_text())
    check_report_shape(rb, 60, 3, 20, with_vlstm=False)
    assert (tmp_path / "b.png").stat().st_size > 5000
    pytest.importorskip("torch")
    # the tiny bundle samples as exported by default (top mode, independent noise); the
    # checkpoint path defaults to the shipped recipe's chain, so it is told the bundle's
    assert main(["evaluate", "--checkpoint", str(run), "--data", str(test_npz), "--steps", "3",
                 "--placement", "top_mode", "--noise", "independent", "--json", str(tmp_path / "c.json")]) == 0
    rc = json.loads((tmp_path / "c.json").read_text())
    for name in ("c2ftp", "c2ftp_coarse"):
        assert np.allclose(rc["models"][name]["minADE"], rb["models"][name]["minADE"], atol=1e-3)
    assert np.allclose(rc["models"]["c2ftp_coarse"]["nll"], rb["models"]["c2ftp_coarse"]["nll"], atol=1e-3)
    assert rc["maneuver_accuracy"] == pytest.approx(rb["maneuver_accuracy"])


def test_predict_npz_and_csv(tiny_bundle, test_npz, tmp_path):
    _, bundle = tiny_bundle
    out = tmp_path / "p.npz"
    assert main(["predict", "--bundle", str(bundle), "--input", str(test_npz), "--out", str(out), "--steps", "3"]) == 0
    with np.load(out) as z:
        assert z["trajectories"].shape == (60, 20, 25, 2)
    csv = tmp_path / "scene.csv"
    lines = (ROOT / "c2ftp" / "assets" / "ngsim_us101_sample.csv").read_text().splitlines()
    header, rows = lines[0], lines[1:]
    keep = [r for r in rows if 296.0 < float(r.split(",")[2]) <= 300.0 + 1e-6]
    csv.write_text("\n".join([header] + keep) + "\n")
    assert main(["predict", "--bundle", str(bundle), "--input", str(csv), "--out", str(out), "--steps", "3"]) == 0
    with np.load(out) as z:
        assert z["trajectories"].shape[0] == z["vehicle_id"].shape[0] >= 2


def test_predict_bad_suffix(tiny_bundle, tmp_path, capsys):
    _, bundle = tiny_bundle
    p = tmp_path / "x.txt"
    p.write_text("1")
    assert main(["predict", "--bundle", str(bundle), "--input", str(p), "--out", str(tmp_path / "o.npz")]) != 0
    assert "expected .npz" in capsys.readouterr().err
    assert not (tmp_path / "o.npz").exists()


def test_export_check_cli(tiny_bundle, test_npz, tmp_path, capsys):
    pytest.importorskip("torch")
    run, _ = tiny_bundle
    assert main(["export", "--checkpoint", str(run), "--out", str(tmp_path / "b"), "--check",
                 "--data", str(test_npz)]) == 0
    out = capsys.readouterr().out
    assert "parity ok" in out and "loop tau=10" in out
    rep = json.loads((tmp_path / "b" / "parity.json").read_text())
    assert rep["max_abs_loop_m"] < 1e-4


def test_predict_json_and_csv_formats_agree_with_npz(tiny_bundle, test_npz, tmp_path):
    _, bundle = tiny_bundle
    base = ["predict", "--bundle", str(bundle), "--input", str(test_npz), "--steps", "3"]
    assert main(base + ["--out", str(tmp_path / "p.npz")]) == 0
    assert main(base + ["--out", str(tmp_path / "p.json")]) == 0
    assert main(base + ["--out", str(tmp_path / "p.txt"), "--format", "csv"]) == 0
    with np.load(tmp_path / "p.npz") as z:
        traj = z["trajectories"]
    js = json.loads((tmp_path / "p.json").read_text())
    assert len(js["targets"]) == 60 and js["dt_s"] == 0.2
    assert np.allclose(np.array(js["targets"][7]["trajectories_m"]), traj[7], atol=1e-4)
    rows = (tmp_path / "p.txt").read_text().splitlines()
    assert rows[0] == "target,sample,step,t_s,x_m,y_m" and len(rows) == 1 + 60 * 20 * 25
    tgt, smp, step, t, x, y = rows[1 + (3 * 20 + 5) * 25 + 24].split(",")
    assert (int(tgt), int(smp), int(step), float(t)) == (3, 5, 25, 5.0)
    assert np.allclose([float(x), float(y)], traj[3, 5, 24], atol=1e-4)


def test_predict_unknown_provider_refused(tiny_bundle, test_npz, tmp_path, capsys):
    _, bundle = tiny_bundle
    assert main(["predict", "--bundle", str(bundle), "--input", str(test_npz), "--out", str(tmp_path / "o.npz"),
                 "--providers", "NoSuchExecutionProvider"]) == 2
    err = capsys.readouterr().err
    assert "NoSuchExecutionProvider" in err and "CPUExecutionProvider" in err
    assert not (tmp_path / "o.npz").exists()


def test_evaluate_source_split_all_says_what_it_evaluated(tiny_bundle, tmp_path, capsys):
    from .conftest import METRIC_DIR, need
    _, bundle = tiny_bundle
    files = sorted(need(METRIC_DIR).glob("*.csv"))[:12]
    counts = {}
    for split in ("test", "all"):
        assert main(["evaluate", "--bundle", str(bundle), "--source", "ngsim-metric", *map(str, files),
                     "--split", split, "--steps", "3", "--json", str(tmp_path / f"{split}.json")]) == 0
        rep = json.loads((tmp_path / f"{split}.json").read_text())
        assert rep["evaluated"]["split"] == split and rep["evaluated"]["samples"] == rep["n_samples"]
        counts[split] = rep["n_samples"]
        assert f"evaluated {rep['n_samples']} samples (split: {split})" in capsys.readouterr().out
    assert counts["all"] > counts["test"] > 0


def test_inspect_ok_and_broken(tiny_bundle, tmp_path, capsys):
    import shutil
    _, bundle = tiny_bundle
    assert main(["inspect", str(bundle)]) == 0
    out = capsys.readouterr().out
    assert "OK" in out and "estimator mlp" in out and "slot_cell int64" in out and "tau tabulated [3, 10, 15]" in out
    assert main(["inspect", str(bundle), "--json"]) == 0
    rep = json.loads(capsys.readouterr().out)
    assert rep["ok"] and all(g["sha256_ok"] for g in rep["graphs"].values())
    b = shutil.copytree(bundle, tmp_path / "b")
    with open(b / "estimator.onnx", "ab") as f:
        f.write(b"\0")
    assert main(["inspect", str(b)]) == 3
    assert "estimator.onnx: sha256 does not match" in capsys.readouterr().out


def test_evaluation_cli_does_not_import_the_top_level_cli():
    import subprocess
    import sys
    code = "import sys, c2ftp.evaluation.cli; print('c2ftp.cli' in sys.modules)"
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert r.returncode == 0 and r.stdout.strip() == "False", r.stderr


def test_evaluate_over_seeds_reports_mean_and_spread(tiny_bundle, test_npz, tmp_path):
    _, bundle = tiny_bundle
    one = {}
    for s in (0, 1):
        assert main(["evaluate", "--bundle", str(bundle), "--data", str(test_npz), "--steps", "3", "--seed", str(s),
                     "--json", str(tmp_path / f"s{s}.json")]) == 0
        one[s] = json.loads((tmp_path / f"s{s}.json").read_text())
    assert main(["evaluate", "--bundle", str(bundle), "--data", str(test_npz), "--steps", "3", "--seeds", "0,1",
                 "--json", str(tmp_path / "both.json")]) == 0
    both = json.loads((tmp_path / "both.json").read_text())
    assert both["seeds"] == [0, 1]
    for met in ("minADE", "minFDE"):
        want = (np.array(one[0]["models"]["c2ftp"][met]) + np.array(one[1]["models"]["c2ftp"][met])) / 2
        assert np.allclose(both["models"]["c2ftp"][met], want, atol=1e-9)
        assert np.allclose(both["spread"]["c2ftp"][met]["per_seed"][1], one[1]["models"]["c2ftp"][met])
    assert one[0]["models"]["c2ftp"]["minADE"] != one[1]["models"]["c2ftp"]["minADE"]  # the seed matters
    assert np.allclose(both["spread"]["cv"]["minADE"]["std"], 0.0)  # deterministic baseline


def test_train_model_set_refuses_unknown_keys_and_bad_values(capsys):
    pytest.importorskip("torch")
    from c2ftp.config import ConfigError, parse_model_overrides
    assert parse_model_overrides(["eps_mlp_dims=64,32,64", "ctx_dim=96", "cv_residual=false"]) == {
        "eps_mlp_dims": (64, 32, 64), "ctx_dim": 96, "cv_residual": False}
    with pytest.raises(ConfigError, match="KEY one of"):
        parse_model_overrides(["eps_widths=1"])
    with pytest.raises(ConfigError, match="'x' is not a int"):
        parse_model_overrides(["ctx_dim=x"])
    with pytest.raises(ConfigError, match="eps_kind='conv'"):
        from c2ftp.config import EDGE, check_model_config
        from dataclasses import replace
        check_model_config(replace(EDGE.model, **parse_model_overrides(["eps_kind=conv"])))


def test_predict_no_plausibility_flag(tiny_bundle, test_npz, tmp_path, capsys):
    _, bundle = tiny_bundle
    with np.load(test_npz) as z:
        arrays = {k: z[k] for k in z.files}
    arrays["hist"] = arrays["hist"] * np.float32(10.0)  # 10x the speeds: refused as implausible
    bad = tmp_path / "bad.npz"
    np.savez(bad, **arrays)
    base = ["predict", "--bundle", str(bundle), "--input", str(bad), "--steps", "3"]
    assert main(base + ["--out", str(tmp_path / "a.npz")]) == 2
    assert "likely cause" in capsys.readouterr().err and not (tmp_path / "a.npz").exists()
    assert main(base + ["--out", str(tmp_path / "b.npz"), "--no-plausibility"]) == 0


def test_evaluation_draws_each_target_from_seed_and_index_whatever_the_chunk(tiny_bundle, test_npz):
    """evaluate feeds the runtime in chunks; target j must draw from (seed, j) all the same, so
    the reported numbers do not depend on the chunk size (the bundle path and the torch path)."""
    from c2ftp.data.samples import SampleSet
    from c2ftp.evaluation.cli import predict_bundle, predict_checkpoint
    run, bundle = tiny_bundle
    s = SampleSet.load(test_npz)
    a = predict_bundle(bundle, s, steps=3, k=6, seed=4, show=False, chunk=7)
    b = predict_bundle(bundle, s, steps=3, k=6, seed=4, show=False, chunk=256)
    # the same noise; the graphs' float sums may differ in the last bits between batch sizes
    # (kernel choice, slot count), a different seed rule by metres
    assert np.allclose(a["samples"], b["samples"], atol=1e-4)
    assert np.allclose(a["refined"], b["refined"], atol=1e-4)
    one = predict_bundle(bundle, s.subset(np.arange(20, 21)), steps=3, k=6, seed=4, show=False)
    assert not np.array_equal(one["samples"][0], a["samples"][20])  # alone it is target 0 of its call
    pytest.importorskip("torch")
    c = predict_checkpoint(run, s, steps=3, k=6, seed=4, show=False, placement="top_mode",
                           noise="independent", chunk=9)
    d = predict_checkpoint(run, s, steps=3, k=6, seed=4, show=False, placement="top_mode",
                           noise="independent", chunk=64)
    assert np.allclose(c["samples"], d["samples"], atol=1e-4)
    assert np.allclose(c["refined"], d["refined"], atol=1e-4)
    assert np.allclose(c["samples"], a["samples"], atol=1e-4)  # and they are the runtime's samples
