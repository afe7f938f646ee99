"""What the README accuracy table and the memory soak report MEAN (benchmarks/accuracy_table.py
rows, benchmarks/memory_soak.py main): the table's 5 s figures, their seed range (min-max at
5 s), miss rates in per cent and the coarse point forecast's RMSE (the mixture mean's where
the report has it); the soak's median and p99 per call and its RSS growth from after the
100th call to the end. Stand-ins everywhere; every number known by hand."""
from __future__ import annotations

import importlib.util
import json
import sys
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]


def load(name):
    spec = importlib.util.spec_from_file_location(f"definitions_{name}", ROOT / "benchmarks" / f"{name}.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def report():
    ade = [0.1, 0.2, 0.3, 0.4, 0.5]
    fde = [1.0, 2.0, 3.0, 4.0, 5.0]
    return {"n_samples": 1234,
            "models": {"c2ftp": {"minADE": ade, "minFDE": fde},
                       "c2ftp_coarse": {"minADE": [2.0] * 5, "minFDE": [2.5, 2.5, 2.5, 2.5, 6.0],
                                        "rmse": [9.0] * 5, "rmse_mixture": [1.0, 1.5, 2.0, 2.5, 3.0]},
                       "cv_grid": {"minADE": [3.0] * 5, "minFDE": [7.0] * 5},
                       "cv": {"minADE": [4.0] * 5, "minFDE": [8.0] * 5, "rmse": [0.5] * 5}},
            "miss_rate_2m": {"c2ftp": 0.125, "c2ftp_coarse": 0.25, "cv_grid": 0.5},
            "spread": {"c2ftp": {"minADE": {"min": [0.0, 0, 0, 0, 0.45], "max": [9.0, 9, 9, 9, 0.55]},
                                 "minFDE": {"min": [0.5, 0, 0, 0, 4.9], "max": [9.0, 9, 9, 9, 5.2]}}}}


def test_accuracy_table_rows_by_hand():
    at = load("accuracy_table")
    rows = at.rows("NGSIM", [("edge", report())])
    assert rows[0] == ("| NGSIM (n = 1,234) | **C2F-TP edge** | 0.10 / 0.20 / 0.30 / 0.40 / **0.500** (0.450-0.550) | "
                       "5.000 (4.900-5.200) | 12.5 % | 1.00 / 1.50 / 2.00 / 2.50 / 3.00 (mixture mean) |")
    assert rows[1] == "| | edge: coarse samples | 2.00 / 2.00 / 2.00 / 2.00 / **2.000** | 6.000 | 25.0 % | |"
    assert rows[2] == "| | kinematic grid, 20 samples | 3.00 / 3.00 / 3.00 / 3.00 / **3.000** | 7.000 | 50.0 % | |"
    assert rows[3] == "| | constant velocity | 4.00 / 4.00 / 4.00 / 4.00 / **4.000** | 8.000 | | 0.50 / 0.50 / 0.50 / 0.50 / 0.50 |"
    old = report()
    del old["models"]["c2ftp_coarse"]["rmse_mixture"], old["spread"]
    assert at.rows("x", [("e", old)])[0].endswith("| 5.000 | 12.5 % | 9.00 / 9.00 / 9.00 / 9.00 / 9.00 (top mode's mean) |")


def test_memory_soak_p50_p99_and_growth_after_the_100th_call(monkeypatch, tmp_path):
    """200 timed calls: 1 ms, every 10th 100 ms (median 1, mean 10.9, p99 100); RSS 100 MB +
    0.01 MB per call made: 101.00 after the 100th call, 102.00 at the end: growth 1.00 (after
    the 101st it would be 0.99)."""
    import c2ftp_runtime
    from c2ftp import benchmark as bm
    ms = load("memory_soak")
    calls, now = [0], [0.0]

    class Fake:
        def __init__(self, bundle, **kw):
            pass

        def predict(self, h, nb, m, seed=0):
            calls[0] += 1
            now[0] += (100.0 if calls[0] % 10 == 0 else 1.0) / 1e3
    monkeypatch.setattr(c2ftp_runtime, "Predictor", Fake)
    monkeypatch.setattr(bm, "machine_info", lambda: {})
    monkeypatch.setattr(bm, "make_inputs", lambda n, npz=None: tuple(np.zeros((n, 1)) for _ in range(3)))
    monkeypatch.setattr(bm, "resident_mb", lambda: 100.0 + 0.01 * calls[0])
    monkeypatch.setattr(ms, "peak", lambda n, chunk, bundle, npz: {"targets": n, "max_batch": chunk, "peak_rss_mb": 1.0})
    monkeypatch.setattr(ms, "time", SimpleNamespace(perf_counter=lambda: now[0]))
    out = tmp_path / "m.json"
    monkeypatch.setattr(sys, "argv", ["memory_soak.py", "--bundle", "b", "--calls", "200", "--json", str(out)])
    ms.main()
    s = json.loads(out.read_text())["soak"]
    assert s["p50_ms"] == pytest.approx(1.0) and s["p99_ms"] == pytest.approx(100.0)
    assert s["rss_after_100_calls_mb"] == pytest.approx(101.0) and s["rss_at_end_mb"] == pytest.approx(102.0)
    assert s["rss_growth_mb"] == pytest.approx(1.0)
    assert np.percentile([1.0] * 180 + [100.0] * 20, 90) != pytest.approx(100.0)  # p90 for p99
    assert s["calls"] == 200 and s["targets_per_call"] == 8


def test_training_seeds_spread_reads_sampling_seed_0_of_the_shipped_model(monkeypatch, tmp_path):
    """Training seed 0 (the shipped model's 3-sampling-seed JSON): its sampling seed 0's 5 s
    values (minFDE 1.0, minADE 0.5, MR 0.1), not the sampling seeds' means (3.0, 1.5, 0.5);
    training seeds 1, 2: their reports' 5 s values (2.0 / 6.0, 1.0 / 3.0, 0.2 / 0.6). The summary:
    mean, population std, min, max over the three training seeds."""
    import runpy

    def five(v):
        return [0.0, 0.0, 0.0, 0.0, v]
    shipped = {"spread": {"c2ftp": {"minADE": {"per_seed": [five(0.5), five(2.5)]},
                                    "minFDE": {"per_seed": [five(1.0), five(5.0)]}}},
               "miss_rate_2m_per_seed": {"c2ftp": [0.1, 0.9]},
               "models": {"c2ftp": {"minADE": five(1.5), "minFDE": five(3.0)},
                          "c2ftp_coarse": {"rmse_mixture": [1.0] * 5}, "cv": {"rmse": [2.0] * 5}},
               "miss_rate_2m": {"c2ftp": 0.5}}
    for name in ("ngsim_metric", "commonroad", "mona"):
        (tmp_path / "models/edge").mkdir(parents=True, exist_ok=True)
        (tmp_path / f"models/edge/eval_{name}.json").write_text(json.dumps(shipped))
        for sd, (ade, fde, mr) in ((1, (1.0, 2.0, 0.2)), (2, (3.0, 6.0, 0.6))):
            (tmp_path / f"runs/seed{sd}").mkdir(parents=True, exist_ok=True)
            (tmp_path / f"runs/seed{sd}/eval_{name}.json").write_text(json.dumps(
                {"models": {"c2ftp": {"minADE": five(ade), "minFDE": five(fde)},
                            "c2ftp_coarse": {"rmse_mixture": [1.0] * 5}, "cv": {"rmse": [2.0] * 5}},
                 "miss_rate_2m": {"c2ftp": mr}}))
    monkeypatch.chdir(tmp_path)
    runpy.run_path(str(ROOT / "benchmarks" / "training_seeds.py"))
    out = json.loads((tmp_path / "models/edge/training_seeds.json").read_text())["domains"]["mona"]
    assert [r["minFDE5"] for r in out["per_seed"]] == [1.0, 2.0, 6.0]
    assert [r["minADE5"] for r in out["per_seed"]] == [0.5, 1.0, 3.0] and [r["MR"] for r in out["per_seed"]] == [0.1, 0.2, 0.6]
    f = out["summary"]["minFDE5"]
    assert f["mean"] == pytest.approx((1 + 2 + 6) / 3) and f["std"] == pytest.approx((14 / 3) ** 0.5)
    assert (f["min"], f["max"]) == (1.0, 6.0)
    assert out["summary"]["MR"]["mean"] == pytest.approx((0.1 + 0.2 + 0.6) / 3)
    assert (3.0 + 2 + 6) / 3 != pytest.approx(f["mean"])  # the shipped model's mean over sampling seeds


def test_bundle_latency_takes_turns_in_blocks_and_summarises_medians_of_rounds():
    """benchmarks/bundle_latency.py on stand-in predictors and a stand-in clock: variant "a"'s
    calls last 1, 2, 9 ms in turn, "b"'s 4 ms; after 3 warm-up calls each, every round runs a
    block of each (one untimed call, then the timed ones); a round's figure is the median of its
    block (a's first block times calls 5-7: 2, 9, 1 ms -> 2, not the mean 4); the
    summary is the median over rounds, its ratio to the first row's bundle and tau at the same
    targets and threads; a --bundle without @TAUS, or without a manifest, is refused by name."""
    import argparse
    from types import SimpleNamespace
    bl = load("bundle_latency")
    now, order = [0.0], []

    class Stand:
        def __init__(self, name, ms):
            self.name, self.ms, self.n = name, ms, 0

        def predict(self, h, nb, m):
            order.append(self.name)
            now[0] += self.ms[self.n % len(self.ms)] / 1e3
            self.n += 1
            return SimpleNamespace(timing={"wall_ms": 1.0, "parts": 1.0, "coarse_cpu_ms": 0.5,
                                           "context_cpu_ms": 0.0, "estimator_cpu_ms": 0.25})
    bl.time = SimpleNamespace(perf_counter=lambda: now[0])
    inputs = (np.zeros((4, 16, 2)), np.zeros((4, 39, 16, 2)), np.zeros((4, 39), bool))
    a, b = Stand("a", [1.0, 2.0, 9.0]), Stand("b", [4.0])
    got = bl.measure({"a": a, "b": b}, inputs, 2, calls=3, rounds=2)
    assert order == ["a"] * 3 + ["b"] * 3 + (["a"] * 4 + ["b"] * 4) * 2
    assert got[0]["a"]["p50_ms"] == pytest.approx(2.0) and got[0]["b"]["p50_ms"] == pytest.approx(4.0)
    assert got[1]["a"]["p50_ms"] == pytest.approx(2.0)  # calls 9-11: 9, 1, 2 ms
    assert got[0]["a"]["split_ms"] == {"coarse": 0.5, "context": 0.0, "estimator": 0.25, "numpy": 0.25}
    rows = [{"bundle": "old", "tau": 10, "threads": 1, "targets": 64,
             "rounds": [{"p50_ms": v, "split_ms": {"coarse": v, "context": 0, "estimator": 0, "numpy": 0}}
                        for v in (100.0, 120.0, 500.0)]},
            {"bundle": "new", "tau": 5, "threads": 1, "targets": 64,
             "rounds": [{"p50_ms": v, "split_ms": {"coarse": v, "context": 0, "estimator": 0, "numpy": 0}}
                        for v in (80.0, 90.0, 60.0)]},
            {"bundle": "new", "tau": 5, "threads": 2, "targets": 64,
             "rounds": [{"p50_ms": 50.0, "split_ms": {"coarse": 1, "context": 0, "estimator": 0, "numpy": 0}}]}]
    out = bl.summarise(rows)
    assert [r["p50_ms"] for r in out] == [120.0, 80.0, 50.0]  # medians (the mean of the first is 240)
    assert out[1]["ratio_to_reference"] == pytest.approx(80.0 / 120.0) and out[0]["ratio_to_reference"] == 1.0
    assert out[2]["ratio_to_reference"] is None  # no reference at 2 threads
    assert out[1]["split_ms"]["coarse"] == 80.0 and out[1]["per_round_p50_ms"] == [80.0, 90.0, 60.0]
    with pytest.raises(argparse.ArgumentTypeError, match="NAME=DIR@TAUS"):
        bl.bundle_arg(f"1.8={ROOT / 'runtime/c2ftp_runtime/bundles/c2ftp-edge'}")
    with pytest.raises(argparse.ArgumentTypeError, match="no manifest.json"):
        bl.bundle_arg("1.8=/nonexistent@5")
    assert bl.bundle_arg(f"x={ROOT / 'runtime/c2ftp_runtime/bundles/c2ftp-edge'}@5,10")[2] == [5, 10]
