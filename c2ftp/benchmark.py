"""Latency benchmark (docs/DESIGN.md §8) at scene scale.

For every bundle, tau in {3, 10, 15}, 1 / 8 / 32 / 64 targets, 1 and 2 threads: the
runtime's calls (and torch eager of the same weights, and optionally a baseline bundle)
interleaved after warm-up; p50/p90/p99, per-target cost, FLOPs per call (torch's
FlopCounterMode on the eager model for matmul-class ops, plus LSTMs counted analytically),
the machine's fp32 matmul rate measured in the same run, the share of that floor reached,
and the share of wall time spent outside onnxruntime's run calls. Report and plot:
``c2ftp.bench_report``.
"""
from __future__ import annotations

from contextlib import contextmanager

import time
from pathlib import Path

import numpy as np

from c2ftp.evaluation.cli import CHECKPOINT_NOISE, CHECKPOINT_PLACEMENT

PAPER_MS = {3: 186, 10: 269, 15: 288}
TAUS = (3, 10, 15)
BATCHES = (1, 8, 32, 64)
REFERENCE_BATCHES = (1, 32)  # the untrained reference preset takes seconds per 32-target call
THREADS = (1, 2)
K = 20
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

    def bind(self, inputs, outputs):
        return self.inner.bind(inputs, outputs)

    def run_binding(self, io):
        t0 = time.perf_counter()
        self.inner.run_binding(io)
        self.clock[0] += time.perf_counter() - t0


class TorchPredictor:
    """The eager torch model doing what Predictor.predict does, for comparison.

    ``all_cells=True`` feeds all 39 grid cells as slots: what a format 1.0 graph computed."""

    def __init__(self, run_dir, steps: int, k: int, all_cells: bool = False, placement: str = CHECKPOINT_PLACEMENT,
                 noise: str = CHECKPOINT_NOISE):
        import torch

        from c2ftp.training.checkpoint import load_run
        self.torch = torch
        self.coarse, self.denoiser, self.preset = load_run(run_dir)
        self.steps, self.k, self.all_cells = steps, k, all_cells
        self.placement, self.noise = placement, noise  # the bundle's (sampling.draw_samples)

    def _slots(self, nb, m):
        from c2ftp.modules.slots import dense_to_slots
        if not self.all_cells:
            return dense_to_slots(nb, m)
        cells = self.torch.arange(m.shape[1]).expand(m.shape[0], -1)
        return nb * m[..., None, None], cells, m

    def predict(self, hist, nbrs, mask, seed=0):
        from c2ftp.modules.coarse_to_fine import coarse_to_fine, runtime_sampler
        torch = self.torch
        with torch.inference_mode():
            h, nb, m = torch.from_numpy(hist), torch.from_numpy(nbrs), torch.from_numpy(mask)
            s_nb, s_cell, s_mask = self._slots(nb, m)
            return coarse_to_fine(self.coarse, self.denoiser, h, s_nb, s_mask, self.steps,
                                  runtime_sampler(self.k, self.placement, self.noise, seed), cells=s_cell).refined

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
        before = self.coarse.encode_all_slots
        self.coarse.encode_all_slots = True  # count what the exported graph computes
        try:
            with FlopCounterMode(display=False) as fc:
                self.predict(hist, nbrs, mask)
        finally:
            self.coarse.encode_all_slots = before
            for hk in hooks:
                hk.remove()
        return float(fc.get_total_flops() + lstm_flops[0])


# calls per turn of the interleaving (--block): the runtime, torch and the baseline take turns
# in blocks, so that each is measured warm while drift hits all alike; 1 = call by call, where
# each call follows the others' (cold caches, and on this VM the heavy baseline leaves the
# core slower for the next ~ms)
DEFAULT_BLOCK = 10


def _timed_predictor(bundle, tau, threads, providers=None):
    from c2ftp_runtime import Predictor
    p = Predictor(bundle, steps=tau, k=K, threads=threads, seed=0, providers=providers)
    clock = [0.0]
    # every worker's sessions (Predictor.sessions: coarse, context, estimator; estimator_one: B = 1)
    p.sessions = [tuple(TimedSession(s, clock) for s in ss) for ss in p.sessions]
    p.estimator_one = [TimedSession(s, clock) for s in p.estimator_one]
    p.coarse, p.context, p.estimator = p.sessions[0]
    return p, clock


def bench_config(bundle, run_dir, tau, batch, threads, inputs, calls, warmup, baseline=None, with_torch=True,
                 block: int = DEFAULT_BLOCK, providers=None):
    """One configuration. ``baseline``: (bundle_dir, run_dir) of another bundle timed in the
    same loop (its FLOPs counted as a format 1.0 graph computes them: all 39 cells)."""
    import torch
    p, clock = _timed_predictor(bundle, tau, threads, providers)
    tp = TorchPredictor(run_dir, tau, K, placement=p.placement, noise=p.noise) if with_torch else None
    bp = _timed_predictor(baseline[0], tau, threads, providers)[0] if baseline else None
    h, nb, m = (x[:batch] for x in inputs)
    torch.set_num_threads(threads)
    for _ in range(warmup):
        p.predict(h, nb, m)
        if tp:
            tp.predict(h, nb, m)
        if bp:
            bp.predict(h, nb, m)
    rt, tt, bt, inside = [], [], [], [0.0]

    def timed(fn, out, track_inside=False):
        clock[0] = 0.0
        t0 = time.perf_counter()
        fn(h, nb, m)
        out.append((time.perf_counter() - t0) * 1e3)
        if track_inside:
            inside[0] += clock[0] * 1e3
    done = 0
    while done < calls:  # interleaved in turns of ``block`` calls each (1: call by call)
        n = min(block, calls - done)
        for _ in range(n):
            timed(p.predict, rt, True)
        if tp:
            for _ in range(n):
                timed(tp.predict, tt)
        if bp:
            for _ in range(n):
                timed(bp.predict, bt)
        done += n
    inside = inside[0]
    flops = (tp or TorchPredictor(run_dir, tau, K, placement=p.placement, noise=p.noise)).flops(h, nb, m)
    r = percentiles(rt)
    out = {"tau": tau, "batch": batch, "threads": threads, "runtime_ms": r,
           "per_target_ms": r["p50"] / batch, "flops": flops, "flops_per_target": flops / batch,
           "runtime_gflops_per_s": flops / (r["p50"] / 1e3) / 1e9,
           "outside_onnxruntime_share": max(0.0, 1.0 - inside / float(np.sum(rt)))}
    if tp:
        out["torch_ms"] = percentiles(tt)
        out["runtime_over_torch_p50"] = r["p50"] / out["torch_ms"]["p50"]
    if bp:
        b = percentiles(bt)
        bflops = TorchPredictor(baseline[1], tau, K, all_cells=True).flops(h, nb, m) if baseline[1] else None
        out["baseline"] = {"runtime_ms": b, "per_target_ms": b["p50"] / batch, "flops": bflops,
                           "speedup_p50": b["p50"] / r["p50"]}
    return out


def make_inputs(n=64, npz: Path | None = None, seed=0):
    """n real targets: a seeded draw from a prepared split (``npz``, e.g. the NGSIM test
    split) or, without one, the busiest moment of the embedded NGSIM sample, topped up."""
    rng = np.random.default_rng(seed)
    if npz is not None:
        from c2ftp_runtime.cli import load_samples
        hist, nbrs, mask = load_samples(Path(npz))  # InputError naming the file when it is not one
        idx = np.sort(rng.choice(len(hist), n, replace=False))
        return hist[idx], nbrs[idx], mask[idx]
    from c2ftp import assets
    s = assets.sample_samples()
    t, counts = np.unique(np.round(s.t_s, 1), return_counts=True)
    busiest = t[np.argmax(counts)]
    idx = np.flatnonzero(np.isclose(s.t_s, busiest))
    if idx.size < n:
        rest = np.setdiff1d(np.arange(len(s)), idx)
        idx = np.concatenate([idx, rng.choice(rest, n - idx.size, replace=False)])
    idx = idx[:n]
    return s.hist[idx], s.nbrs[idx], s.nbrs_mask[idx]


def run_benchmark(bundles: dict, calls: int = 100, warmup: int = 5, quick: bool = False,
                  max_seconds_per_config: float = 120.0, baseline=None, inputs_npz=None,
                  batches=BATCHES, block: int = DEFAULT_BLOCK, providers=None, progress_cb=print) -> dict:
    """bundles: {preset: (bundle_dir, run_dir, trained: bool)}; baseline: (bundle_dir,
    run_dir or None), timed beside the first (trained) bundle."""
    inputs = make_inputs(max(batches), inputs_npz)
    floor = {str(th): matmul_gflops(th) for th in THREADS}
    results = []
    for preset, (bundle, run_dir, trained) in bundles.items():
        use_base = baseline if trained else None
        for th in THREADS:
            for b in (batches if trained else [x for x in REFERENCE_BATCHES if x in batches] or batches[:1]):
                for tau in TAUS:
                    n, wu = calls, warmup
                    if not quick:  # keep slow configurations (reference, big scenes) within budget
                        probe = bench_config(bundle, run_dir, tau, b, th, inputs, 1, 0, use_base,
                                             block=block, providers=providers)
                        per_call_s = (probe["runtime_ms"]["p50"] + probe["torch_ms"]["p50"]
                                      + (probe["baseline"]["runtime_ms"]["p50"] if use_base else 0)) / 1e3
                        if per_call_s * calls > max_seconds_per_config:
                            n = int(max(MIN_CALLS_SLOW, max_seconds_per_config / max(per_call_s, 1e-6)))
                            wu = 0  # seconds per call: the probe was the warm-up
                    r = bench_config(bundle, run_dir, tau, b, th, inputs, n, wu, use_base,
                                     block=block, providers=providers)
                    r.update(preset=preset, trained_weights=trained,
                             compute_floor_ratio=r["runtime_gflops_per_s"] / floor[str(th)])
                    results.append(r)
                    msg = (f"{preset:>9} tau={tau:>2} B={b:>2} threads={th}: runtime p50 "
                           f"{r['runtime_ms']['p50']:8.2f} ms, torch p50 {r['torch_ms']['p50']:8.2f} ms")
                    if "baseline" in r:
                        msg += (f", baseline p50 {r['baseline']['runtime_ms']['p50']:8.2f} ms "
                                f"({r['baseline']['speedup_p50']:.1f}x)")
                    progress_cb(msg + f" (n={r['runtime_ms']['n']})")
    return {"schema": "c2ftp-bench/2", "machine": machine_info(), "matmul_gflops_per_s": floor,
            "paper_ms": {str(k): v for k, v in PAPER_MS.items()},
            "paper_note": "the paper's figures are the authors' GPU timings (one prediction)",
            "flops_method": "torch.utils.flop_counter.FlopCounterMode on the eager model (every "
                            "slot encoded, as exported) + LSTM gates analytically",
            "inputs": str(inputs_npz) if inputs_npz else "embedded NGSIM sample",
            "baseline": str(baseline[0]) if baseline else None,
            "providers": providers or ["CPUExecutionProvider"], "interleave_block": block, "k": K, "quick": quick, "results": results}


def maxrss_mb(ru_maxrss: int) -> float:
    """getrusage's peak resident memory in MB (1e6 bytes): KiB on Linux and BSD, bytes on macOS."""
    import sys
    return ru_maxrss * (1 if sys.platform == "darwin" else 1024) / 1e6


def resident_mb() -> float:
    """This process's resident memory now, in MB (1e6 bytes): /proc/self/statm's resident pages
    times the machine's page size (4 KiB here, 16-64 KiB on some ARM kernels). Without /proc (not
    Linux) the peak so far (getrusage)."""
    import os
    try:
        with open("/proc/self/statm") as f:
            return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 1e6
    except OSError:
        import resource
        return maxrss_mb(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss)


def machine_info() -> dict:
    import os
    import platform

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


@contextmanager
def busy_core(on: bool = True):
    """A busy-loop process (``python -c "while 1: pass"``) beside a measurement: another process
    holding a core, as in a car's computer. Ended (by its pid) on leaving; ``on`` False: nothing."""
    import subprocess
    import sys
    import time
    proc = subprocess.Popen([sys.executable, "-c", "while 1: pass"]) if on else None
    try:
        if proc:
            time.sleep(0.5)
        yield
    finally:
        if proc:
            proc.terminate()
            proc.wait()


def run_bench_cli(a) -> None:
    import tempfile

    from c2ftp import assets
    from c2ftp.bench_report import markdown, plot
    from c2ftp.config import REFERENCE
    from c2ftp.io import atomic_write_bytes, atomic_write_json
    from c2ftp.training.checkpoint import save_untrained_run
    from c2ftp_export.bundle import export_bundle
    bundle = Path(a.bundle) if a.bundle else assets.bundle_dir()
    run_dir = Path(a.checkpoint) if a.checkpoint else assets.run_dir()
    baseline = None
    if a.baseline:
        base_run = Path(a.baseline) / "run"
        baseline = (Path(a.baseline), base_run if (base_run / "denoiser.pt").exists() else None)
    batches = tuple(a.batches) if a.batches else BATCHES
    providers = a.providers.split(",") if a.providers else None
    with tempfile.TemporaryDirectory() as tmp:
        bundles = {"edge": (bundle, run_dir, True)}
        if not a.edge_only:
            ref_run = save_untrained_run(Path(tmp) / "ref_run", REFERENCE)
            export_bundle(ref_run, Path(tmp) / "ref_bundle")
            bundles["reference"] = (Path(tmp) / "ref_bundle", ref_run, False)
        calls = 3 if a.quick else a.calls
        rep = run_benchmark(bundles, calls=calls, warmup=1 if a.quick else 5, quick=a.quick,
                            max_seconds_per_config=a.max_seconds, baseline=baseline,
                            inputs_npz=Path(a.inputs) if a.inputs else None, batches=batches,
                            block=max(1, a.block or DEFAULT_BLOCK), providers=providers)
    md = markdown(rep)
    print(md)
    atomic_write_json(Path(a.json), rep)
    if a.markdown:
        atomic_write_bytes(Path(a.markdown), (md + "\n").encode())
    if a.plot:
        plot(rep, Path(a.plot))
    print(f"wrote {a.json}" + (f" and {a.plot}" if a.plot else ""))
