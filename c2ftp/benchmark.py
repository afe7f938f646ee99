"""Latency benchmark (DESIGN.md §8): the runtime against torch eager of the same weights.

For each preset, tau in {3, 10, 15}, batch in {1, 32}, threads in {1, 2}: runtime and torch
calls interleaved after warm-up, p50/p90/p99, FLOPs per prediction (torch's FlopCounterMode
on the eager model for matmul-class ops, plus LSTMs counted analytically), the machine's fp32
matrix-multiply rate measured in the same run, achieved GFLOP/s and its ratio to that rate,
and the share of wall time spent outside onnxruntime's run calls.
"""
from __future__ import annotations

import json
import platform
import time
from pathlib import Path

import numpy as np

PAPER_MS = {3: 186, 10: 269, 15: 288}
TAUS = (3, 10, 15)
BATCHES = (1, 32)
THREADS = (1, 2)
MIN_CALLS_SLOW = 3  # configurations whose single call takes seconds get at least this many


def percentiles(ts_ms):
    a = np.asarray(ts_ms)
    return {"p50": float(np.percentile(a, 50)), "p90": float(np.percentile(a, 90)),
            "p99": float(np.percentile(a, 99)), "n": int(a.size)}


def matmul_gflops(threads: int, n: int = 1024, repeats: int = 10) -> float:
    """fp32 square matmul rate of this machine (torch/MKL-DNN), best of ``repeats``."""
    import torch
    torch.set_num_threads(threads)
    a, b = torch.randn(n, n), torch.randn(n, n)
    for _ in range(2):
        a @ b
    best = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        a @ b
        best = min(best, time.perf_counter() - t0)
    return 2 * n ** 3 / best / 1e9


class TimedSession:
    """Wraps a runtime Session and accumulates the seconds spent inside onnxruntime."""

    def __init__(self, inner, clock):
        self.inner, self.clock = inner, clock

    def run(self, feeds, check=True):
        t0 = time.perf_counter()
        out = self.inner.run(feeds, check)
        self.clock[0] += time.perf_counter() - t0
        return out


class TorchPredictor:
    """The eager torch model doing what Predictor.predict does, for comparison."""

    def __init__(self, run_dir, steps: int, k: int):
        import torch

        from c2ftp.training.checkpoint import load_run
        self.torch = torch
        self.coarse, self.denoiser, self.preset = load_run(run_dir)
        self.steps, self.k = steps, k

    def predict(self, hist, nbrs, mask, seed=0):
        from c2ftp.losses.gaussian import sample_bivariate
        from c2ftp_runtime.sampling import trajectory_noise
        torch = self.torch
        with torch.inference_mode():
            h, nb, m = torch.from_numpy(hist), torch.from_numpy(nbrs), torch.from_numpy(mask)
            gauss, p_lat, p_lon = self.coarse(h, nb, m)
            mode = self.coarse.mode_probs(p_lat, p_lon).argmax(-1)
            g = gauss[torch.arange(gauss.shape[0]), mode]
            z = torch.from_numpy(trajectory_noise(seed, g.shape[0], self.k, g.shape[1]))
            chi = self.denoiser.context(h, nb, m)
            return self.denoiser.refine(sample_bivariate(g, z), chi, self.steps)

    def flops(self, hist, nbrs, mask) -> float:
        torch = self.torch
        from torch.utils.flop_counter import FlopCounterMode
        lstm_flops = [0]

        def hook(mod, inp, out):
            x = inp[0]
            n, t = x.shape[0], x.shape[1]
            lstm_flops[0] += 2 * 4 * mod.hidden_size * (mod.input_size + mod.hidden_size) * n * t
        hooks = [m.register_forward_hook(hook) for m in list(self.coarse.modules()) + list(self.denoiser.modules())
                 if isinstance(m, torch.nn.LSTM)]
        dense = self.coarse.dense_neighbours
        self.coarse.dense_neighbours = True  # count what the exported graph computes
        try:
            with FlopCounterMode(display=False) as fc:
                self.predict(hist, nbrs, mask)
        finally:
            self.coarse.dense_neighbours = dense
            for hk in hooks:
                hk.remove()
        return float(fc.get_total_flops() + lstm_flops[0])


def bench_config(bundle, run_dir, tau, batch, threads, inputs, calls, warmup):
    import torch

    from c2ftp_runtime import Predictor
    p = Predictor(bundle, steps=tau, k=20, threads=threads, seed=0)
    clock = [0.0]
    p.coarse, p.context, p.estimator = (TimedSession(s, clock) for s in (p.coarse, p.context, p.estimator))
    tp = TorchPredictor(run_dir, tau, 20)
    h, nb, m = (x[:batch] for x in inputs)
    torch.set_num_threads(threads)
    for _ in range(warmup):
        p.predict(h, nb, m)
        tp.predict(h, nb, m)
    rt, tt, inside = [], [], 0.0
    for _ in range(calls):  # interleaved
        clock[0] = 0.0
        t0 = time.perf_counter()
        p.predict(h, nb, m)
        rt.append((time.perf_counter() - t0) * 1e3)
        inside += clock[0] * 1e3
        t0 = time.perf_counter()
        tp.predict(h, nb, m)
        tt.append((time.perf_counter() - t0) * 1e3)
    flops = tp.flops(h, nb, m)
    r, t = percentiles(rt), percentiles(tt)
    return {"tau": tau, "batch": batch, "threads": threads, "runtime_ms": r, "torch_ms": t,
            "runtime_over_torch_p50": r["p50"] / t["p50"], "flops": flops,
            "runtime_gflops_per_s": flops / (r["p50"] / 1e3) / 1e9,
            "outside_onnxruntime_share": max(0.0, 1.0 - inside / float(np.sum(rt)))}


def make_inputs(n=32, seed=0):
    """A real 32-target scene from the embedded sample (the moment with most vehicles)."""
    from c2ftp import assets
    s = assets.sample_samples()
    t, counts = np.unique(np.round(s.t_s, 1), return_counts=True)
    busiest = t[np.argmax(counts)]
    idx = np.flatnonzero(np.isclose(s.t_s, busiest))
    rng = np.random.default_rng(seed)
    if idx.size < n:
        idx = np.concatenate([idx, rng.choice(len(s), n - idx.size, replace=False)])
    idx = idx[:n]
    return s.hist[idx], s.nbrs[idx], s.nbrs_mask[idx]


def run_benchmark(bundles: dict, calls: int = 100, warmup: int = 5, quick: bool = False,
                  max_seconds_per_config: float = 120.0, progress_cb=print) -> dict:
    """bundles: {preset: (bundle_dir, run_dir, trained: bool)}."""
    inputs = make_inputs()
    floor = {str(th): matmul_gflops(th) for th in THREADS}
    results = []
    for preset, (bundle, run_dir, trained) in bundles.items():
        for th in THREADS:
            for b in BATCHES:
                for tau in TAUS:
                    n, wu = calls, warmup
                    if not quick:  # keep slow configurations (reference, 32 targets) within budget
                        probe = bench_config(bundle, run_dir, tau, b, th, inputs, 1, 0)
                        per_call_s = (probe["runtime_ms"]["p50"] + probe["torch_ms"]["p50"]) / 1e3
                        if per_call_s * calls > max_seconds_per_config:
                            n = int(max(MIN_CALLS_SLOW, max_seconds_per_config / max(per_call_s, 1e-6)))
                            wu = 0  # seconds per call: the probe was the warm-up
                    r = bench_config(bundle, run_dir, tau, b, th, inputs, n, wu)
                    r.update(preset=preset, trained_weights=trained,
                             compute_floor_ratio=r["runtime_gflops_per_s"] / floor[str(th)])
                    results.append(r)
                    progress_cb(f"{preset:>9} tau={tau:>2} B={b:>2} threads={th}: runtime p50 "
                                f"{r['runtime_ms']['p50']:8.2f} ms, torch p50 {r['torch_ms']['p50']:8.2f} ms "
                                f"(n={r['runtime_ms']['n']})")
    return {"schema": "c2ftp-bench/1", "machine": machine_info(), "matmul_gflops_per_s": floor,
            "paper_ms": {str(k): v for k, v in PAPER_MS.items()},
            "paper_note": "the paper's figures are the authors' GPU timings (one prediction)",
            "flops_method": "torch.utils.flop_counter.FlopCounterMode on the eager model (dense "
                            "neighbour path, as exported) + LSTM gates analytically",
            "quick": quick, "results": results}


def machine_info() -> dict:
    import os

    import onnxruntime
    cpu = platform.processor()
    try:
        for line in open("/proc/cpuinfo"):
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    import torch
    return {"cpu": cpu, "logical_cores": os.cpu_count(), "python": platform.python_version(),
            "onnxruntime": onnxruntime.__version__, "torch": torch.__version__, "numpy": np.__version__}


def markdown(rep: dict) -> str:
    rows = [f"Machine: {rep['machine']['cpu']} ({rep['machine']['logical_cores']} logical cores); "
            f"fp32 matmul {rep['matmul_gflops_per_s']['1']:.0f} GFLOP/s (1 thread), "
            f"{rep['matmul_gflops_per_s']['2']:.0f} GFLOP/s (2 threads). Paper: authors' GPU figures.", "",
            "| preset | tau | B | thr | runtime p50 / p90 / p99 ms | torch p50 ms | rt/torch | GFLOP | GFLOP/s | of floor | outside ORT | paper ms |",
            "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rep["results"]:
        rt = r["runtime_ms"]
        w = "" if r["trained_weights"] else "*"
        rows.append(f"| {r['preset']}{w} | {r['tau']} | {r['batch']} | {r['threads']} | "
                    f"{rt['p50']:.2f} / {rt['p90']:.2f} / {rt['p99']:.2f} | {r['torch_ms']['p50']:.2f} | "
                    f"{r['runtime_over_torch_p50']:.2f} | {r['flops'] / 1e9:.3f} | {r['runtime_gflops_per_s']:.1f} | "
                    f"{100 * r['compute_floor_ratio']:.0f} % | {100 * r['outside_onnxruntime_share']:.1f} % | "
                    f"{rep['paper_ms'][str(r['tau'])]} |")
    if any(not r["trained_weights"] for r in rep["results"]):
        rows += ["", "\\* untrained (random) weights of that preset: timing only."]
    return "\n".join(rows)


def plot(rep: dict, path: Path) -> None:
    import io

    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from c2ftp.io import atomic_write_bytes
    fig, axes = plt.subplots(1, 2, figsize=(11, 4), sharey=False)
    for ax, b in zip(axes, BATCHES):
        for r_preset in sorted({r["preset"] for r in rep["results"]}):
            for th, ls in ((1, "-"), (2, ":")):
                rs = [r for r in rep["results"] if r["preset"] == r_preset and r["batch"] == b and r["threads"] == th]
                if not rs:
                    continue
                taus = [r["tau"] for r in rs]
                ax.plot(taus, [r["runtime_ms"]["p50"] for r in rs], "o" + ls, label=f"{r_preset} runtime, {th} thr")
                ax.plot(taus, [r["torch_ms"]["p50"] for r in rs], "x" + ls, alpha=0.6, label=f"{r_preset} torch, {th} thr")
        ax.plot(list(PAPER_MS), list(PAPER_MS.values()), "k--", label="paper (authors' GPU)")
        ax.set_yscale("log")
        ax.set_xlabel("tau (reverse steps)")
        ax.set_ylabel("p50 latency (ms)")
        ax.set_title(f"{b} target{'s' if b > 1 else ''}, K = 20")
        ax.grid(alpha=0.3, which="both")
    axes[0].legend(fontsize=7)
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110)
    plt.close(fig)
    atomic_write_bytes(Path(path), buf.getvalue())


def run_bench_cli(a) -> None:
    import tempfile

    from c2ftp import assets
    from c2ftp.config import REFERENCE
    from c2ftp.io import atomic_write_json
    from c2ftp.training.checkpoint import save_untrained_run
    from c2ftp_export.bundle import export_bundle
    bundle = Path(a.bundle) if a.bundle else assets.bundle_dir()
    run_dir = Path(a.checkpoint) if a.checkpoint else assets.RUN_DIR
    with tempfile.TemporaryDirectory() as tmp:
        bundles = {"edge": (bundle, run_dir, True)}
        if not a.edge_only:
            ref_run = save_untrained_run(Path(tmp) / "ref_run", REFERENCE)
            export_bundle(ref_run, Path(tmp) / "ref_bundle")
            bundles["reference"] = (Path(tmp) / "ref_bundle", ref_run, False)
        calls = 3 if a.quick else a.calls
        rep = run_benchmark(bundles, calls=calls, warmup=1 if a.quick else 5, quick=a.quick,
                            max_seconds_per_config=a.max_seconds)
    print(markdown(rep))
    atomic_write_json(Path(a.json), rep)
    if a.plot:
        plot(rep, Path(a.plot))
    print(f"wrote {a.json}" + (f" and {a.plot}" if a.plot else ""))
