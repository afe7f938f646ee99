"""Memory and soak benchmark of the runtime (a script, not a test).

    python benchmarks/memory_soak.py [--bundle DIR] [--inputs data/metric/test.npz] \
        [--json benchmarks/results/memory_soak.json]

1. Peak RSS of one ``Predictor.predict`` on 1,000 and 5,000 targets (tau = 10, K = 20, 1
   thread), each in a fresh process, for the default internal chunk and for chunks of 32 /
   512 (target: 5,000 targets below 1.5 GB).
2. Soak: 2,000 calls of 8 targets in one process; RSS after the first 100 calls and at the
   end (target: growth <= 5 MB), p50 / p99 per call.
"""
from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]

PEAK_CODE = """
import resource, sys, numpy as np
from c2ftp.benchmark import make_inputs
from c2ftp_runtime import Predictor
n, chunk, bundle, npz = int(sys.argv[1]), int(sys.argv[2]), sys.argv[3], sys.argv[4] or None
reps = -(-n // 1000)
h, nb, m = (np.concatenate([a] * reps)[:n] for a in make_inputs(min(n, 1000), npz))
before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
p = Predictor(bundle, steps=10, k=20, threads=1, max_batch=chunk)
out = p.predict(h, nb, m)
print(before, resource.getrusage(resource.RUSAGE_SELF).ru_maxrss, out.trajectories.shape[0])
"""


def peak(n: int, chunk: int, bundle: str, npz: str | None) -> dict:
    from c2ftp.benchmark import maxrss_mb
    r = subprocess.run([sys.executable, "-c", PEAK_CODE, str(n), str(chunk), bundle, npz or ""],
                       capture_output=True, text=True, check=True, cwd=ROOT)
    before, after, got = (int(v) for v in r.stdout.split())
    return {"targets": n, "max_batch": chunk, "peak_rss_mb": maxrss_mb(after), "rss_before_predict_mb": maxrss_mb(before)}


def main() -> None:
    from c2ftp import assets
    from c2ftp.benchmark import machine_info, make_inputs, resident_mb
    from c2ftp.io import atomic_write_json
    from c2ftp_runtime import Predictor
    from c2ftp_runtime.predictor import DEFAULT_MAX_BATCH
    ap = argparse.ArgumentParser()
    ap.add_argument("--bundle", default=str(assets.BUNDLE_DIR))
    ap.add_argument("--inputs", default=None)
    ap.add_argument("--calls", type=int, default=2000)
    ap.add_argument("--json", default=None)
    a = ap.parse_args()
    rep = {"machine": machine_info(), "bundle": a.bundle, "units": "MB = 1e6 bytes", "peaks": []}
    for n in (1000, 5000):
        for chunk in sorted({32, DEFAULT_MAX_BATCH, 512}):
            r = peak(n, chunk, a.bundle, a.inputs)
            rep["peaks"].append(r)
            print(f"{n} targets, max_batch {chunk}: peak RSS {r['peak_rss_mb']:.0f} MB", flush=True)
    h, nb, m = (x[:8] for x in make_inputs(8, Path(a.inputs) if a.inputs else None))
    p = Predictor(a.bundle, steps=10, k=20, threads=1)
    ts, rss_at_100 = [], None
    for i in range(a.calls):
        t0 = time.perf_counter()
        p.predict(h, nb, m, seed=i)
        ts.append((time.perf_counter() - t0) * 1e3)
        if i == 99:
            rss_at_100 = resident_mb()
    end = resident_mb()
    rep["soak"] = {"calls": a.calls, "targets_per_call": 8, "tau": 10, "k": 20, "p50_ms": statistics.median(ts),
                   "p99_ms": float(np.percentile(ts, 99)), "rss_after_100_calls_mb": rss_at_100,
                   "rss_at_end_mb": end, "rss_growth_mb": end - rss_at_100}
    s = rep["soak"]
    print(f"soak: {a.calls} calls of 8 targets: p50 {s['p50_ms']:.2f} ms, p99 {s['p99_ms']:.2f} ms, "
          f"RSS {s['rss_after_100_calls_mb']:.1f} -> {s['rss_at_end_mb']:.1f} MB (growth {s['rss_growth_mb']:+.2f} MB)")
    if a.json:
        atomic_write_json(Path(a.json), rep)


if __name__ == "__main__":
    main()
