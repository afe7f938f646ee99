"""What the sample placement and the sample noise cost per prediction (1 thread, K = 20).

    python -m lab.levers.sampling_cost --bundle c2ftp/assets/c2ftp-edge --inputs data/metric/test.npz \
        [--targets 1,32,64] [--calls 60] [--steps 10] [--json lab/levers/sampling_cost.json]

One Predictor per variant (placement x noise) on the same bundle and targets, called in turn
call by call (so that the machine's drift hits every variant alike); p50 and p90 per
variant and scene size, and the ratio of each p50 to the first variant's.
"""
from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path

from c2ftp.benchmark import machine_info, make_inputs
from c2ftp.io import atomic_write_json
from c2ftp_runtime import Predictor

VARIANTS = (("top_mode", "independent"), ("by_probability", "independent"),
            ("by_probability", "latin_hypercube"))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--bundle", default="c2ftp/assets/c2ftp-edge")
    ap.add_argument("--inputs", type=Path, default=None, help="prepared .npz to draw targets from")
    ap.add_argument("--targets", default="1,32,64")
    ap.add_argument("--calls", type=int, default=60)
    ap.add_argument("--steps", type=int, default=10)
    ap.add_argument("--json", type=Path, default=None)
    a = ap.parse_args(argv)
    preds = {f"{p}/{n}": Predictor(a.bundle, steps=a.steps, k=20, threads=1, placement=p, noise=n)
             for p, n in VARIANTS}
    out = {"machine": machine_info(), "bundle": a.bundle, "steps": a.steps, "calls": a.calls, "rows": []}
    for n in (int(v) for v in a.targets.split(",")):
        x = make_inputs(n, a.inputs)
        for p in preds.values():  # warm-up
            p.predict(*x)
        times = {name: [] for name in preds}
        for _ in range(a.calls):
            for name, p in preds.items():
                t0 = time.perf_counter()
                p.predict(*x)
                times[name].append((time.perf_counter() - t0) * 1e3)
        base = statistics.median(times[next(iter(preds))])
        for name, ts in times.items():
            q = statistics.quantiles(ts, n=10)
            row = {"targets": n, "variant": name, "p50_ms": statistics.median(ts), "p90_ms": q[-1],
                   "ratio_to_first": statistics.median(ts) / base}
            out["rows"].append(row)
            print(f"{n:>3} targets  {name:<32} p50 {row['p50_ms']:8.2f} ms  p90 {row['p90_ms']:8.2f} ms  "
                  f"x{row['ratio_to_first']:.3f}", flush=True)
    if a.json:
        atomic_write_json(a.json, out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
