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
    want = {"c2ftp": {"minADE", "minFDE"}, "c2ftp_coarse": {"rmse", "minADE", "minFDE"},
            "cv": {"rmse", "minADE", "minFDE"}}
    if with_vlstm:
        want["vlstm"] = {"rmse", "minADE", "minFDE"}
    assert {k: set(v) for k, v in rep["models"].items()} == want
    for mets in rep["models"].values():
        for vals in mets.values():
            assert len(vals) == 5 and all(np.isfinite(vals)) and all(v >= 0 for v in vals)
    cv = rep["models"]["cv"]
    assert cv["minADE"][-1] < cv["minFDE"][-1]


def test_evaluate_bundle_and_checkpoint_agree(tiny_bundle, test_npz, tmp_path, capsys):
    run, bundle = tiny_bundle
    assert main(["evaluate", "--bundle", str(bundle), "--data", str(test_npz), "--steps", "3",
                 "--json", str(tmp_path / "b.json"), "--plot", str(tmp_path / "b.png")]) == 0
    assert "| c2ftp | minADE |" in capsys.readouterr().out
    rb = json.loads((tmp_path / "b.json").read_text())
    check_report_shape(rb, 60, 3, 20, with_vlstm=False)
    assert (tmp_path / "b.png").stat().st_size > 5000
    pytest.importorskip("torch")
    assert main(["evaluate", "--checkpoint", str(run), "--data", str(test_npz), "--steps", "3",
                 "--json", str(tmp_path / "c.json")]) == 0
    rc = json.loads((tmp_path / "c.json").read_text())
    for name in ("c2ftp", "c2ftp_coarse"):
        assert np.allclose(rc["models"][name]["minADE"], rb["models"][name]["minADE"], atol=1e-3)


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
