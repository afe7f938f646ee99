"""`c2ftp bench --quick`: schema and finite positive figures (never the speed itself)."""
from __future__ import annotations

import json

import numpy as np
import pytest

from c2ftp.cli import main

from .conftest import ROOT

BASELINE_1_0 = ROOT / "runtime" / "tests" / "fixtures" / "c2ftp-edge-1.0"


def test_bench_quick_schema_with_baseline(tiny_bundle, tmp_path):
    pytest.importorskip("torch")
    run, bundle = tiny_bundle
    out = tmp_path / "bench.json"
    assert main(["bench", "--bundle", str(bundle), "--checkpoint", str(run), "--json", str(out),
                 "--quick", "--edge-only", "--batches", "1,4", "--baseline", str(BASELINE_1_0),
                 "--plot", str(tmp_path / "b.png"), "--markdown", str(tmp_path / "b.md")]) == 0
    rep = json.loads(out.read_text())
    assert rep["schema"] == "c2ftp-bench/2" and rep["quick"] is True and rep["k"] == 20
    assert set(rep["paper_ms"]) == {"3", "10", "15"}
    assert all(v > 0 and np.isfinite(v) for v in rep["matmul_gflops_per_s"].values())
    keys = {(r["tau"], r["batch"], r["threads"]) for r in rep["results"]}
    assert keys == {(t, b, th) for t in (3, 10, 15) for b in (1, 4) for th in (1, 2)}
    for r in rep["results"]:
        for k in ("runtime_ms", "torch_ms"):
            assert all(np.isfinite(r[k][p]) and r[k][p] > 0 for p in ("p50", "p90", "p99"))
            assert r[k]["p50"] <= r[k]["p90"] <= r[k]["p99"] and r[k]["n"] == 3
        for k in ("flops", "runtime_gflops_per_s", "compute_floor_ratio", "runtime_over_torch_p50"):
            assert np.isfinite(r[k]) and r[k] > 0
        assert r["per_target_ms"] == pytest.approx(r["runtime_ms"]["p50"] / r["batch"])
        assert 0.0 <= r["outside_onnxruntime_share"] < 1.0
        b = r["baseline"]
        assert b["speedup_p50"] == pytest.approx(b["runtime_ms"]["p50"] / r["runtime_ms"]["p50"])
        # the 1.0 graph encodes all 39 cells with a transformer estimator: far more work
        assert b["flops"] > 5 * r["flops"]
    # FLOPs grow with tau and with the batch
    f = {(r["tau"], r["batch"]): r["flops"] for r in rep["results"] if r["threads"] == 1}
    assert f[(3, 1)] < f[(10, 1)] < f[(15, 1)] < f[(15, 4)]
    assert (tmp_path / "b.png").stat().st_size > 5000
    md = (tmp_path / "b.md").read_text()
    assert "speed-up" in md and md.count("\n| edge |") == 12
