"""The benchmark's pieces, fast: percentiles, the timed session's clock, the inputs, one
configuration on the untrained bundle, and run_benchmark's loop over presets, threads,
batches and taus (with a recorded stand-in for each configuration). Speed itself is never
asserted; `c2ftp bench --quick` end to end is tests/test_bench.py."""
from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("torch")

from c2ftp import benchmark as bm  # noqa: E402


@pytest.fixture(autouse=True)
def torch_threads():
    """bench_config sets torch's thread count for the process: put it back after each test."""
    import torch
    n = torch.get_num_threads()
    yield
    torch.set_num_threads(n)


def test_percentiles_of_known_timings():
    r = bm.percentiles([1.0, 2.0, 3.0, 4.0, 100.0])
    assert r == {"p50": 3.0, "p90": pytest.approx(61.6), "p99": pytest.approx(96.16), "n": 5}


def test_timed_session_adds_only_the_time_inside_the_session():
    import time

    class Slow:
        def run(self, feeds, check):
            time.sleep(0.02)
            return (feeds, check)

        def bind(self, inputs, outputs):
            return ("io", inputs, outputs)

        def run_binding(self, io):
            time.sleep(0.02)

    clock = [1.0]
    s = bm.TimedSession(Slow(), clock)
    assert s.run({"a": 1}, False) == ({"a": 1}, False)
    assert 1.015 < clock[0] < 1.5
    assert s.bind("i", "o") == ("io", "i", "o")
    s.run_binding(None)
    assert 1.035 < clock[0] < 2.0


def test_matmul_rate_is_two_n_cubed_over_the_best_time(monkeypatch):
    times = iter([0.0, 0.5, 1.0, 1.25, 2.0, 3.0])  # three calls: 0.5, 0.25, 1.0 s

    monkeypatch.setattr(bm.time, "perf_counter", lambda: next(times))
    assert bm.matmul_gflops(1, n=100, repeats=3) == pytest.approx(2 * 100 ** 3 / 0.25 / 1e9)


def test_inputs_are_the_busiest_moment_of_the_sample_topped_up_or_a_seeded_draw(tmp_path):
    from c2ftp import assets
    s = assets.sample_samples()
    t, counts = np.unique(np.round(s.t_s, 1), return_counts=True)
    busiest = np.flatnonzero(np.isclose(s.t_s, t[np.argmax(counts)]))
    h, nb, m = bm.make_inputs(n=busiest.size + 3)
    assert np.array_equal(h[:busiest.size], s.hist[busiest]) and h.shape[0] == busiest.size + 3
    assert nb.shape == (busiest.size + 3, 39, 16, 2) and m.shape == (busiest.size + 3, 39)
    assert np.array_equal(bm.make_inputs(n=2)[0], s.hist[busiest[:2]])
    n = 20
    hist = np.arange(n, dtype=np.float32)[:, None, None] * np.ones((1, 16, 2), np.float32)
    np.savez(tmp_path / "t.npz", hist=hist, nbrs=np.zeros((n, 39, 16, 2), np.float32), nbrs_mask=np.zeros((n, 39), bool))
    h, _, _ = bm.make_inputs(n=5, npz=tmp_path / "t.npz", seed=3)
    want = np.sort(np.random.default_rng(3).choice(n, 5, replace=False))
    assert h[:, 0, 0].tolist() == want.tolist()


def test_one_configuration_reports_consistent_figures(tiny_bundle):
    run, bundle = tiny_bundle
    inputs = bm.make_inputs(n=4)
    r = bm.bench_config(bundle, run, 3, 2, 1, inputs, calls=3, warmup=1, baseline=(bundle, run), block=2)
    assert (r["tau"], r["batch"], r["threads"]) == (3, 2, 1)
    assert r["runtime_ms"]["n"] == r["torch_ms"]["n"] == r["baseline"]["runtime_ms"]["n"] == 3
    p50 = r["runtime_ms"]["p50"]
    assert r["per_target_ms"] == pytest.approx(p50 / 2) and r["flops_per_target"] == pytest.approx(r["flops"] / 2)
    assert r["runtime_gflops_per_s"] == pytest.approx(r["flops"] / (p50 / 1e3) / 1e9)
    assert r["runtime_over_torch_p50"] == pytest.approx(p50 / r["torch_ms"]["p50"])
    assert 0.0 < r["outside_onnxruntime_share"] < 1.0  # the runtime's own numpy work is never nothing
    b = r["baseline"]
    assert b["speedup_p50"] == pytest.approx(b["runtime_ms"]["p50"] / p50)
    assert b["per_target_ms"] == pytest.approx(b["runtime_ms"]["p50"] / 2)
    assert b["flops"] > r["flops"] > 0  # the baseline counted with every cell encoded
    # FLOPs grow with tau and the batch
    assert bm.bench_config(bundle, run, 10, 2, 1, inputs, 1, 0, with_torch=False)["flops"] > r["flops"]
    assert "torch_ms" not in bm.bench_config(bundle, run, 3, 4, 1, inputs, 1, 0, with_torch=False)


def test_run_benchmark_loops_over_presets_threads_batches_and_taus(monkeypatch):
    calls = []

    def fake(bundle, run_dir, tau, batch, threads, inputs, n, warmup, base, block=None, providers=None):
        calls.append((bundle, tau, batch, threads, n, warmup, base))
        p50 = 2000.0 if bundle == "ref" else 1.0  # the reference preset: 2 s per call
        out = {"runtime_ms": {"p50": p50, "n": n}, "torch_ms": {"p50": 3.0}, "runtime_gflops_per_s": 10.0}
        if base:
            out["baseline"] = {"runtime_ms": {"p50": 5.0}, "speedup_p50": 5.0}
        return out
    monkeypatch.setattr(bm, "bench_config", fake)
    monkeypatch.setattr(bm, "matmul_gflops", lambda th: 100.0 * th)
    monkeypatch.setattr(bm, "make_inputs", lambda n, npz=None: ("inputs", n))
    bundles = {"edge": ("edge", "run", True), "ref": ("ref", "refrun", False)}
    lines = []
    rep = bm.run_benchmark(bundles, calls=10, warmup=2, quick=False, max_seconds_per_config=15.0,
                           baseline=("base", None), batches=(1, 8, 32), progress_cb=lines.append)
    timed = [c for c in calls if not (c[4] == 1 and c[5] == 0)]  # the probes: 1 call, no warm-up
    edge = [c for c in timed if c[0] == "edge"]
    assert [(c[1], c[2], c[3]) for c in edge] == [(t, b, th) for th in (1, 2) for b in (1, 8, 32) for t in (3, 10, 15)]
    assert all(c[4] == 10 and c[5] == 2 and c[6] == ("base", None) for c in edge)
    ref = [c for c in timed if c[0] == "ref"]
    assert [(c[2], c[3]) for c in ref] == [(b, th) for th in (1, 2) for b in (1, 32) for _ in range(3)]
    # 2.003 s per call (runtime + torch) x 10 calls > 15 s: int(15 / 2.003) = 7 calls, the probe the warm-up
    assert all(c[4] == 7 and c[5] == 0 and c[6] is None for c in ref)
    assert len(rep["results"]) == len(edge) + len(ref) == 18 + 12
    r0 = rep["results"][0]
    assert r0["preset"] == "edge" and r0["trained_weights"] is True and r0["compute_floor_ratio"] == 0.1
    assert rep["results"][9]["compute_floor_ratio"] == 0.05  # 2 threads: floor 200 GFLOP/s
    assert rep["matmul_gflops_per_s"] == {"1": 100.0, "2": 200.0} and rep["baseline"] == "base"
    assert rep["paper_ms"] == {"3": 186, "10": 269, "15": 288} and rep["k"] == 20 and rep["quick"] is False
    assert lines[0] == ("     edge tau= 3 B= 1 threads=1: runtime p50     1.00 ms, torch p50     3.00 ms, "
                        "baseline p50     5.00 ms (5.0x) (n=10)")
    calls.clear()
    bm.run_benchmark({"ref": ("ref", "refrun", False)}, calls=10, warmup=2, max_seconds_per_config=1.0, batches=(1,),
                     progress_cb=lines.append)
    assert {c[4] for c in calls if c[5] == 0 and c[4] != 1} == {3}  # at least MIN_CALLS_SLOW = 3 calls
    calls.clear()
    q = bm.run_benchmark({"ref": ("ref", "refrun", False)}, calls=3, warmup=1, quick=True, batches=(4, 8),
                         progress_cb=lines.append)
    assert [(c[2], c[4], c[5]) for c in calls] == [(4, 3, 1)] * 6  # no reference batch asked: the first
    assert q["inputs"] == "embedded NGSIM sample" and q["baseline"] is None and q["quick"] is True


def test_bench_cli_passes_its_options_and_writes_every_output(monkeypatch, tmp_path, capsys):
    """`c2ftp bench` with run_benchmark recorded: the shipped bundle and run by default, a
    baseline's run only when it has a denoiser, --quick's 3 calls and 1 warm-up, --block and
    --providers, then the JSON, the table and the plot."""
    import json

    from c2ftp import assets
    from c2ftp.cli import main

    from .test_bench_report import report, result
    got = {}

    def fake(bundles, **kw):
        got.update(bundles=bundles, **kw)
        return report([result(3, 1)])
    monkeypatch.setattr(bm, "run_benchmark", fake)
    base = tmp_path / "base"
    (base / "run").mkdir(parents=True)
    out = tmp_path / "b.json"
    assert main(["bench", "--json", str(out), "--quick", "--edge-only", "--baseline", str(base), "--block", "4",
                 "--providers", "CPUExecutionProvider,Other", "--batches", "1,2", "--markdown", str(tmp_path / "b.md"),
                 "--plot", str(tmp_path / "b.png"), "--max-seconds", "7"]) == 0
    assert got["bundles"] == {"edge": (assets.bundle_dir(), assets.run_dir(), True)}
    assert got["baseline"] == (base, None)  # no denoiser.pt in its run: no FLOPs for it
    assert (got["calls"], got["warmup"], got["quick"], got["block"], got["batches"]) == (3, 1, True, 4, (1, 2))
    assert got["providers"] == ["CPUExecutionProvider", "Other"] and got["max_seconds_per_config"] == 7.0
    assert got["inputs_npz"] is None
    assert json.loads(out.read_text())["results"][0]["tau"] == 3
    md = (tmp_path / "b.md").read_text()
    assert md.endswith("\n") and md.strip() in capsys.readouterr().out
    assert (tmp_path / "b.png").read_bytes()[:4] == b"\x89PNG"
    got.clear()
    (base / "run" / "denoiser.pt").write_bytes(b"")
    inputs = tmp_path / "x.npz"
    assert main(["bench", "--json", str(out), "--edge-only", "--baseline", str(base), "--calls", "9",
                 "--inputs", str(inputs), "--bundle", str(tmp_path), "--checkpoint", str(base)]) == 0
    assert got["bundles"] == {"edge": (tmp_path, base, True)} and got["baseline"] == (base, base / "run")
    assert (got["calls"], got["warmup"], got["quick"], got["block"], got["batches"]) == (9, 5, False, 10, bm.BATCHES)
    assert got["providers"] is None and got["inputs_npz"] == inputs


def test_resident_memory_is_the_kernels_count_in_megabytes():
    """/proc/self/statm's resident pages x 4 KiB, against /proc/self/status's VmRSS (kB)."""
    from pathlib import Path

    status = Path("/proc/self/status")
    if not status.exists():
        pytest.skip("no /proc (not Linux): the resource fallback is used")
    kb = next(int(line.split()[1]) for line in status.read_text().splitlines() if line.startswith("VmRSS:"))
    assert bm.resident_mb() == pytest.approx(kb * 1024 / 1e6, rel=0.05)


def test_resident_memory_counts_pages_of_the_machines_size(monkeypatch):
    """statm's second field is resident pages: 250 pages of 16 KiB (an ARM kernel) are 4.096 MB."""
    import io
    import os

    monkeypatch.setattr(bm, "open", lambda path: io.StringIO("1000 250 10 1 0 300 0\n"), raising=False)
    monkeypatch.setattr(os, "sysconf", lambda name: {"SC_PAGE_SIZE": 16384}[name])
    assert bm.resident_mb() == pytest.approx(4.096, abs=1e-12)


def test_resident_memory_without_proc_is_the_peak_in_kib(monkeypatch):
    """No /proc/self/statm (not Linux): getrusage's peak, KiB on Linux and BSD (2,000 KiB are
    2.048 MB), bytes on macOS."""
    import resource
    from types import SimpleNamespace

    def no_proc(path):
        raise FileNotFoundError(path)
    monkeypatch.setattr(bm, "open", no_proc, raising=False)
    monkeypatch.setattr(resource, "getrusage", lambda who: SimpleNamespace(ru_maxrss=2000) if who == resource.RUSAGE_SELF else None)
    assert bm.resident_mb() == pytest.approx(2.048, abs=1e-12)
    monkeypatch.setattr("sys.platform", "darwin")
    assert bm.resident_mb() == pytest.approx(0.002, abs=1e-12)


def stand_in_predictor(all_cells=False):
    """A TorchPredictor without a checkpoint: a coarse module with one LSTM (3 -> 5) and a
    Linear (3 -> 4), a denoiser with one LSTM (4 -> 6); its predict runs them on known shapes
    and notes what encode_all_slots was meanwhile."""
    import torch
    p = object.__new__(bm.TorchPredictor)
    p.torch, p.all_cells = torch, all_cells
    p.coarse = torch.nn.Module()
    p.coarse.lstm, p.coarse.lin, p.coarse.encode_all_slots = torch.nn.LSTM(3, 5, batch_first=True), torch.nn.Linear(3, 4), False
    p.denoiser = torch.nn.Module()
    p.denoiser.lstm = torch.nn.LSTM(4, 6)
    p.seen = []

    def predict(hist, nbrs, mask):
        p.seen.append(p.coarse.encode_all_slots)
        p.coarse.lstm(torch.zeros(2, 7, 3))  # batch first: n 2, t 7
        p.coarse.lin(torch.zeros(2, 3))  # addmm 2 x 3 x 4: 2 * 24 FLOPs
        p.denoiser.lstm(torch.zeros(2, 3, 4))  # time first: t 2, n 3
    p.predict = predict
    return p


def test_flops_are_the_counted_ops_plus_each_lstm_call_analytically():
    """2 x 4 gates x hidden x (input + hidden) per step and sequence: 2*4*5*8*14 = 4480 and
    2*4*6*10*6 = 2880, plus the Linear's 48 FlopCounterMode counts; counted with every slot
    encoded (as exported), the flag restored, the hooks removed (a second count is the same)."""
    p = stand_in_predictor()
    assert p.flops(None, None, None) == 4480 + 2880 + 48
    assert p.seen == [True] and p.coarse.encode_all_slots is False
    assert not p.coarse.lstm._forward_hooks and not p.denoiser.lstm._forward_hooks
    assert p.flops(None, None, None) == 4480 + 2880 + 48


def test_all_cells_feeds_every_cell_as_a_slot_zeroed_where_empty():
    import torch
    p = stand_in_predictor(all_cells=True)
    nb, m = torch.full((2, 39, 16, 2), 3.0), torch.zeros(2, 39, dtype=torch.bool)
    m[0, 5] = m[1, 38] = True
    s_nb, cells, s_mask = p._slots(nb, m)
    assert torch.equal(cells, torch.arange(39).expand(2, -1)) and s_mask is m
    want = torch.zeros_like(nb)
    want[0, 5] = want[1, 38] = 3.0
    assert torch.equal(s_nb, want)


@pytest.mark.parametrize("cpuinfo, want", [
    ("processor\t: 0\nmodel name\t: ACME Z: 9 @ 2.0GHz \nmodel name\t: the second core\n", "ACME Z: 9 @ 2.0GHz"),
    ("processor\t: 0\nflags\t: fpu\n", "fallback-cpu"),  # no model name (some ARM kernels)
    (None, "fallback-cpu"),  # no /proc/cpuinfo
])
def test_machine_info_names_the_first_cpu_model_else_the_platforms(monkeypatch, cpuinfo, want):
    import io
    import os
    import platform

    def fake_open(path):
        assert path == "/proc/cpuinfo"
        if cpuinfo is None:
            raise FileNotFoundError(path)
        return io.StringIO(cpuinfo)
    monkeypatch.setattr(bm, "open", fake_open, raising=False)
    monkeypatch.setattr(platform, "processor", lambda: "fallback-cpu")
    info = bm.machine_info()
    assert info["cpu"] == want and info["logical_cores"] == os.cpu_count()
    assert info["python"] == platform.python_version() and info["numpy"] == np.__version__


def test_matmul_rate_defaults_two_square_operands_two_warmups_and_ten_timed(monkeypatch):
    """threads handed to torch; two n x n operands (n 1024); 2 untimed products, then 10 timed
    ones lasting 0.5, 0.25, 0.125, 0.5, ... s: the best is 0.125 s."""
    import torch
    made, products, threads = [], [], []

    class Operand:
        def __init__(self, *shape):
            made.append(shape)

        def __matmul__(self, other):
            products.append(None)
    monkeypatch.setattr(torch, "randn", Operand)
    monkeypatch.setattr(torch, "set_num_threads", threads.append)
    gaps = [0.5, 0.25, 0.125] + [0.5] * 7  # start 10 k, end 10 k + gap: exact in binary
    ticks = iter([v for k, g in enumerate(gaps, 1) for v in (10.0 * k, 10.0 * k + g)])
    monkeypatch.setattr(bm.time, "perf_counter", lambda: next(ticks))
    got = bm.matmul_gflops(3)
    assert threads == [3] and made == [(1024, 1024), (1024, 1024)] and len(products) == 2 + 10
    assert got == 2 * 1024 ** 3 / 0.125 / 1e9


def test_timed_session_checks_the_feeds_by_default():
    class Echo:
        def run(self, feeds, check):
            return check
    assert bm.TimedSession(Echo(), [0.0]).run({}) is True


def test_timed_predictor_is_the_bundle_at_the_tau_k_and_threads_asked(tmp_path):
    """K samples (20) even where the bundle's own default differs (7 here)."""
    import json
    import shutil

    from c2ftp_runtime import DEFAULT_BUNDLE
    b = tmp_path / "b"
    shutil.copytree(DEFAULT_BUNDLE, b)
    m = json.loads((b / "manifest.json").read_text())
    m["diffusion"]["k"] = 7
    (b / "manifest.json").write_text(json.dumps(m))
    p, clock = bm._timed_predictor(b, 3, 2)
    assert (p.steps, p.k, p.threads, clock) == (3, bm.K, 2, [0.0])
    assert all(isinstance(s, bm.TimedSession) for s in (p.coarse, p.context, p.estimator))


def test_one_configuration_builds_its_predictors_at_its_tau_threads_providers_and_sampling(tiny_bundle, monkeypatch):
    """The runtime and the baseline at the configuration's tau, threads and providers; the
    torch model with the bundle's placement and noise (the tiny bundle's top_mode /
    independent, not TorchPredictor's defaults), the baseline's FLOPs with every cell."""
    run, bundle = tiny_bundle
    timed, torch_made = [], []
    real_timed, real_torch = bm._timed_predictor, bm.TorchPredictor

    def spy_timed(b, tau, threads, providers=None):
        timed.append((b, tau, threads, providers))
        return real_timed(b, tau, threads, providers)

    class SpyTorch(real_torch):
        def __init__(self, run_dir, steps, k, all_cells=False, **kw):
            torch_made.append((run_dir, steps, k, all_cells, kw))
            super().__init__(run_dir, steps, k, all_cells=all_cells, **kw)
    monkeypatch.setattr(bm, "_timed_predictor", spy_timed)
    monkeypatch.setattr(bm, "TorchPredictor", SpyTorch)
    cpu = ["CPUExecutionProvider"]
    bm.bench_config(bundle, run, 3, 2, 2, bm.make_inputs(n=2), calls=1, warmup=0, baseline=(bundle, run), providers=cpu)
    assert timed == [(bundle, 3, 2, cpu), (bundle, 3, 2, cpu)]
    assert torch_made == [(run, 3, bm.K, False, {"placement": "top_mode", "noise": "independent"}), (run, 3, bm.K, True, {})]


def test_one_configuration_on_a_stand_in_clock(monkeypatch):
    """Each runtime call lasts 5 ms of which 2 ms inside onnxruntime (the sessions' clock); 1
    MFLOP a call: p50 5 ms, per target 2.5 ms, 0.2 GFLOP/s, 60 % outside onnxruntime."""
    now, clock = [0.0], [0.0]

    class Runtime:
        placement, noise = "top_mode", "independent"

        def predict(self, h, nb, m):
            now[0] += 0.005
            clock[0] += 0.002

    class Flops:
        def __init__(self, *a, **kw):
            pass

        def flops(self, h, nb, m):
            return 1e6
    monkeypatch.setattr(bm, "_timed_predictor", lambda *a: (Runtime(), clock))
    monkeypatch.setattr(bm, "TorchPredictor", Flops)
    monkeypatch.setattr(bm.time, "perf_counter", lambda: now[0])
    inputs = tuple(np.zeros((2, 1)) for _ in range(3))
    r = bm.bench_config("b", "r", 3, 2, 1, inputs, calls=3, warmup=2, with_torch=False, block=2)
    assert r["runtime_ms"]["p50"] == pytest.approx(5.0) and r["runtime_ms"]["n"] == 3
    assert r["per_target_ms"] == pytest.approx(2.5) and r["runtime_gflops_per_s"] == pytest.approx(0.2)
    assert r["outside_onnxruntime_share"] == pytest.approx(0.6)


def fake_configs(monkeypatch, ms):
    """bench_config replaced by a recorder whose runtime / torch / baseline p50s are ms[bundle]."""
    calls = []

    def fake(bundle, run_dir, tau, batch, threads, inputs, n, warmup, base, block=None, providers=None):
        calls.append(dict(bundle=bundle, run_dir=run_dir, tau=tau, batch=batch, threads=threads, inputs=inputs, n=n, warmup=warmup,
                          base=base, block=block, providers=providers))
        rt, tt, bt = ms[bundle]
        out = {"runtime_ms": {"p50": rt, "n": n}, "torch_ms": {"p50": tt}, "runtime_gflops_per_s": 1.0}
        if base:
            out["baseline"] = {"runtime_ms": {"p50": bt}, "speedup_p50": 1.0}
        return out
    monkeypatch.setattr(bm, "bench_config", fake)
    monkeypatch.setattr(bm, "matmul_gflops", lambda th: 1.0)
    monkeypatch.setattr(bm, "make_inputs", lambda n, npz=None: ("inputs", n))
    return calls


def test_the_call_budget_counts_the_baseline_and_the_probe_is_the_configuration(monkeypatch):
    """Budget 3 s: edge (with the baseline) costs 100.01 + 150 + 250 ms a call, 6.0 s for 12
    calls: int(3 / 0.50001) = 5 calls, no warm-up; ref (no baseline) 125 + 125 ms, exactly 3 s
    for 12: within budget, all 12 with their 2 warm-ups. Each probe (1 call, no warm-up) is the
    configuration it measures."""
    calls = fake_configs(monkeypatch, {"edge": (100.01, 150.0, 250.0), "ref": (125.0, 125.0, None)})
    rep = bm.run_benchmark({"edge": ("edge", "run", True), "ref": ("ref", "refrun", False)}, calls=12, warmup=2,
                           max_seconds_per_config=3.0, baseline=("base", None), batches=(1,), block=4,
                           providers=["XnnpackExecutionProvider"], inputs_npz="test.npz", progress_cb=lambda line: None)
    assert (rep["inputs"], rep["providers"], rep["interleave_block"]) == ("test.npz", ["XnnpackExecutionProvider"], 4)
    assert [t["run_dir"] for t in calls[1::2]] == ["run"] * 6 + ["refrun"] * 6
    probes, timed = calls[0::2], calls[1::2]
    assert all(p["n"] == 1 and p["warmup"] == 0 for p in probes)
    for p, t in zip(probes, timed):
        assert {k: v for k, v in p.items() if k not in ("n", "warmup")} == {k: v for k, v in t.items() if k not in ("n", "warmup")}
        assert (t["inputs"], t["block"], t["providers"]) == (("inputs", 1), 4, ["XnnpackExecutionProvider"])
    assert {(t["n"], t["warmup"]) for t in timed if t["bundle"] == "edge"} == {(5, 0)}
    assert {(t["n"], t["warmup"]) for t in timed if t["bundle"] == "ref"} == {(12, 2)}


def test_run_benchmark_defaults_100_calls_5_warmups_120_s(monkeypatch):
    """1.2001 s a call x 100 calls is just over 120 s: int(120 / 1.2001) = 99 calls."""
    calls = fake_configs(monkeypatch, {"fast": (1.0, 1.0, None), "slow": (600.05, 600.05, None)})
    rep = bm.run_benchmark({"fast": ("fast", "r", False), "slow": ("slow", "r", False)}, batches=(1,),
                           progress_cb=lambda line: None)
    assert rep["providers"] == ["CPUExecutionProvider"] and rep["interleave_block"] == bm.DEFAULT_BLOCK == 10
    timed = [c for c in calls if not (c["n"] == 1 and c["warmup"] == 0)]
    assert {(c["n"], c["warmup"]) for c in timed if c["bundle"] == "fast"} == {(100, 5)}
    assert {(c["n"], c["warmup"]) for c in timed if c["bundle"] == "slow"} == {(99, 0)}
