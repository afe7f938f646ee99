"""What the benchmark's figures MEAN (c2ftp/benchmark.py bench_config): on stand-in predictors
and a stand-in clock whose timed calls last 1, 2, 3, 4 and 100 ms (so that p50, p90, p99 and
the mean all differ), after a 1000 ms warm-up call that must not count."""
from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("torch")

from c2ftp import benchmark as bm  # noqa: E402

RUNTIME_MS = [1.0, 2.0, 3.0, 4.0, 100.0]
INSIDE_MS = [0.5, 1.0, 1.5, 2.0, 10.0]  # of each runtime call, inside onnxruntime
TORCH_MS = [2.0, 4.0, 6.0, 8.0, 40.0]
BASE_MS = [10.0, 20.0, 30.0, 40.0, 400.0]
WARMUP_MS = 1000.0


@pytest.fixture(autouse=True)
def torch_threads():
    import torch
    n = torch.get_num_threads()
    yield
    torch.set_num_threads(n)


def stand_ins(monkeypatch):
    now = [0.0]

    class Timed:
        placement, noise = "top_mode", "independent"

        def __init__(self, ms, inside, clock):
            self.ms, self.inside, self.clock = iter([WARMUP_MS] + ms), iter([WARMUP_MS] + inside), clock

        def predict(self, h, nb, m):
            now[0] += next(self.ms) / 1e3
            self.clock[0] += next(self.inside) / 1e3

    def timed_predictor(bundle, tau, threads, providers=None):
        clock = [0.0]
        if bundle == "bundle":
            return Timed(RUNTIME_MS, INSIDE_MS, clock), clock
        return Timed(BASE_MS, BASE_MS, clock), clock

    class Torch:
        def __init__(self, run_dir, steps, k, all_cells=False, **kw):
            self.all_cells = all_cells
            self.ms = iter([WARMUP_MS] + TORCH_MS)

        def predict(self, h, nb, m):
            now[0] += next(self.ms) / 1e3

        def flops(self, h, nb, m):
            return 4e6 if self.all_cells else 1e6  # per call, the batch of 2

    monkeypatch.setattr(bm, "_timed_predictor", timed_predictor)
    monkeypatch.setattr(bm, "TorchPredictor", Torch)
    monkeypatch.setattr(bm.time, "perf_counter", lambda: now[0])


def test_bench_config_figures_by_hand(monkeypatch):
    stand_ins(monkeypatch)
    inputs = tuple(np.zeros((2, 1)) for _ in range(3))
    r = bm.bench_config("bundle", "run", 3, 2, 1, inputs, calls=5, warmup=1, baseline=("base", "base_run"), block=2)
    rt = r["runtime_ms"]
    # numpy's linear percentiles of 1, 2, 3, 4, 100: p50 3; p90 4 + 0.6 x 96; p99 4 + 0.96 x 96
    assert rt == {"p50": pytest.approx(3.0), "p90": pytest.approx(4 + 0.6 * 96), "p99": pytest.approx(4 + 0.96 * 96), "n": 5}
    assert np.mean(RUNTIME_MS) == 22.0 and rt["p90"] != pytest.approx(rt["p99"])
    # per target: the median call over the batch of 2 (not p90 / 2 = 30.8, nor the mean / 2 = 11)
    assert r["per_target_ms"] == pytest.approx(3.0 / 2)
    assert r["flops"] == 1e6 and r["flops_per_target"] == pytest.approx(1e6 / 2)
    # throughput: the call's FLOPs over the median call's seconds
    assert r["runtime_gflops_per_s"] == pytest.approx(1e6 / 3e-3 / 1e9)
    # outside onnxruntime: 1 - (time inside over every timed call) / (their wall time), the
    # warm-up left out: 1 - 15 / 110 (the mean of the per-call shares would be 0.58)
    assert r["outside_onnxruntime_share"] == pytest.approx(1 - 15 / 110)
    assert np.mean([1 - i / m for i, m in zip(INSIDE_MS, RUNTIME_MS)]) != pytest.approx(1 - 15 / 110)
    assert 1 - (15 + 1000) / (110 + 1000) != pytest.approx(1 - 15 / 110)
    # torch: its median 6 ms (mean 12); the runtime's p50 over torch's p50 = 0.5 (inverted: 2)
    assert r["torch_ms"]["p50"] == pytest.approx(6.0) and r["torch_ms"]["n"] == 5
    assert r["runtime_over_torch_p50"] == pytest.approx(3.0 / 6.0)
    # the baseline: median 30 ms; speed-up = baseline p50 / runtime p50 = 10 (inverted 0.1)
    b = r["baseline"]
    assert b["runtime_ms"]["p50"] == pytest.approx(30.0)
    assert b["speedup_p50"] == pytest.approx(30.0 / 3.0)
    assert b["per_target_ms"] == pytest.approx(30.0 / 2)
    assert b["flops"] == 4e6  # counted with every cell encoded (all_cells)


def test_compute_floor_ratio_is_the_runtime_rate_over_the_same_threads_matmul_rate(monkeypatch):
    def fake(bundle, run_dir, tau, batch, threads, inputs, n, warmup, base, block=None, providers=None):
        return {"tau": tau, "threads": threads, "runtime_ms": {"p50": 1.0, "n": n}, "torch_ms": {"p50": 1.0},
                "runtime_gflops_per_s": 6.0 * threads}
    monkeypatch.setattr(bm, "bench_config", fake)
    monkeypatch.setattr(bm, "matmul_gflops", lambda th: {1: 40.0, 2: 60.0}[th])
    monkeypatch.setattr(bm, "make_inputs", lambda n, npz=None: None)
    rep = bm.run_benchmark({"edge": ("b", "r", True)}, calls=2, warmup=0, quick=True, batches=(1,),
                           progress_cb=lambda line: None)
    ratios = {(x["threads"], x["tau"]): x["compute_floor_ratio"] for x in rep["results"]}
    assert ratios[(1, 3)] == pytest.approx(6.0 / 40.0) and ratios[(2, 15)] == pytest.approx(12.0 / 60.0)
    assert 12.0 / 40.0 != pytest.approx(12.0 / 60.0)  # the 1-thread floor for a 2-thread run
