"""Native C++ core against numpy: featurizing a 100-vehicle scene, and the arithmetic of one
tau = 10 loop (K = 20 Philox samples + Box-Muller + bivariate sampling + 10 reverse updates,
without the graphs), for 1 and 32 targets. Median of N calls, same process, interleaved.

    python benchmarks/native_core.py [--calls 200]
"""
from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

from c2ftp_runtime import featurize as npf
from c2ftp_runtime import philox, sampling

try:
    from c2ftp_runtime import _native
except ImportError:  # pragma: no cover
    _native = None


def scene(n_veh=100, seed=0):
    rng = np.random.default_rng(seed)
    cols = []
    for v in range(n_veh):
        t = np.round(np.arange(-3.5, 1e-9, 0.1), 1)
        lane = rng.integers(1, 6)
        y0, spd = rng.uniform(0, 400), rng.uniform(5, 20)
        cols.append((np.full(t.size, v), t, (lane - 0.5) * 3.66 + rng.normal(0, 0.2, t.size),
                     y0 + spd * (t + 3.5), np.full(t.size, lane)))
    return [np.concatenate(c) for c in zip(*cols)]


def loop_numpy(g, b, k, a_tab, b_tab):
    z = philox.standard_normal(0, (b, k, 25, 2))
    y = sampling.sample_bivariate(g, z)
    eps = np.full_like(y, 0.1)
    for a, bb in zip(a_tab, b_tab):
        e = eps.copy()
        y *= np.float32(a)
        e *= np.float32(bb)
        y -= e
    return y


def loop_native(g, b, k, a_tab, b_tab):
    z = _native.standard_normal(0, 0, b * k * 50).reshape(b, k, 25, 2)
    y = _native.sample_bivariate(g, z)
    eps = np.full_like(y, 0.1)
    for a, bb in zip(a_tab, b_tab):
        _native.reverse_step(y, eps, a, bb, 0.0, None)
    return y


def median_ms(f, calls):
    f()
    ts = []
    for _ in range(calls):
        t0 = time.perf_counter()
        f()
        ts.append((time.perf_counter() - t0) * 1e3)
    return statistics.median(ts)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--calls", type=int, default=200)
    a = ap.parse_args()
    if _native is None:
        raise SystemExit("the native core is not built: pip install . with a C++ compiler")
    vid, t, x, y, lane = scene()
    rows = [("featurize 100-vehicle scene (3.5 s at 10 Hz)",
             median_ms(lambda: npf.featurize_scene(vid, t, x, y, lane), a.calls),
             median_ms(lambda: _native.featurize_scene(vid, t, x, y, lane, 0.2, 16, 13, 3, 4.572, 1e-3), a.calls))]
    from c2ftp_runtime.scheduler import Scheduler, linear_betas
    tab = Scheduler(linear_betas(100, 1e-4, 5e-2)).table(10)
    for b in (1, 32):
        rng = np.random.default_rng(0)
        g = np.concatenate([rng.normal(0, 5, (b, 25, 2)), rng.uniform(0.1, 3, (b, 25, 2)),
                            rng.uniform(-0.9, 0.9, (b, 25, 1))], -1).astype(np.float32)
        rows.append((f"tau=10 loop arithmetic, B={b}, K=20",
                     median_ms(lambda: loop_numpy(g, b, 20, tab["a"], tab["b"]), a.calls),
                     median_ms(lambda: loop_native(g, b, 20, tab["a"], tab["b"]), a.calls)))
    print("| work | numpy ms | native ms | speed-up |\n|---|---|---|---|")
    for name, n_ms, c_ms in rows:
        print(f"| {name} | {n_ms:.3f} | {c_ms:.3f} | {n_ms / c_ms:.1f}x |")


if __name__ == "__main__":
    main()
