"""Dense scenes in real time: this runtime side by side with 1.6's, in one process, interleaved.

    # 1.6's runtime, unshipped, as a package named c2ftp_runtime16 in a folder of its own:
    mkdir -p /tmp/c2ftp16 && git archive 023e3f3 runtime/c2ftp_runtime | tar -x -C /tmp/c2ftp16 \
        && mv /tmp/c2ftp16/runtime/c2ftp_runtime /tmp/c2ftp16/c2ftp_runtime16 \
        && cp runtime/c2ftp_runtime/_native*.so /tmp/c2ftp16/c2ftp_runtime16/
    python benchmarks/scene_levers.py calls --baseline /tmp/c2ftp16 --inputs data/metric/test.npz \
        [--targets 1,32,64] [--calls 10] [--rounds 6] [--busy] --json benchmarks/results/edge_calls.json
    # the 1.6 bundle through 1.6's runtime against another bundle through this one (e.g. the shipped):
    python benchmarks/scene_levers.py calls --baseline /tmp/c2ftp16 --bundle runtime/tests/fixtures/c2ftp-edge-1.6 \
        --new-bundle runtime/c2ftp_runtime/bundles/c2ftp-edge --inputs data/metric/test.npz [--busy] --json ...
    python benchmarks/scene_levers.py replay --baseline /tmp/c2ftp16 \
        ../shared/data/mona/east/C-DEU_MONAEast-2_1200_T-1279.xml [--busy] --json benchmarks/results/edge_replay.json

``calls``: whole predictions of 1 / 32 / 64 real targets (a seeded draw of the NGSIM test split),
tau = 10, K = 20: 1.6 on one thread, this runtime at threads = 1 and threads = 2, round-robin
call by call, in rounds; wall-time medians, the calling thread's CPU-time medians for the
one-thread variants, the ratios to 1.6 (over all rounds, and over the rounds in which other
processes used at most --quiet-below cores: /proc/stat's busy time less this process's), where the time goes (c2ftp-runtime bench's split) and whether
the outputs are 1.6's bit for bit. ``replay``: `c2ftp replay` of a recording at 10 Hz through
1.6 (one thread) and this runtime (threads 1 and 2, and threads 2 with a 30 ms budget), in
alternating rounds; tick p50 / p99 per configuration and round. ``--busy``: a busy-loop process
(``python -c "while 1: pass"``) runs beside the measurement. The machine's load average is
recorded before and after (other processes share it).
"""
from __future__ import annotations

import argparse
import importlib.util
import os
import statistics
import sys
import time
from pathlib import Path

import numpy as np

from c2ftp.benchmark import busy_core as busy
from c2ftp_runtime import DEFAULT_BUNDLE, Predictor
from c2ftp_runtime.cli import split_of
from c2ftp_runtime.io import atomic_write_json


def machine() -> dict:
    from c2ftp.benchmark import machine_info
    return {**machine_info(), "loadavg_before": os.getloadavg()}


def baseline_module(folder: str):
    """1.6's runtime package (``folder``/c2ftp_runtime16), loaded from its path by name (the
    import system's path untouched)."""
    init = Path(folder).resolve() / "c2ftp_runtime16" / "__init__.py"
    spec = importlib.util.spec_from_file_location("c2ftp_runtime16", init, submodule_search_locations=[str(init.parent)])
    mod = importlib.util.module_from_spec(spec)
    sys.modules["c2ftp_runtime16"] = mod  # its relative imports resolve through this entry
    spec.loader.exec_module(mod)
    return mod


def _cpu_jiffies() -> tuple[int, int]:
    """(busy, total) jiffies of all cores since boot (/proc/stat)."""
    v = [int(x) for x in open("/proc/stat").readline().split()[1:9]]
    idle = v[3] + v[4]
    return sum(v) - idle, sum(v)


class OthersLoad:
    """Cores used by other processes over a stretch: all cores' busy time (/proc/stat) less this
    process's (os.times), over the wall time."""

    def __enter__(self):
        self.t, self.j, self.me = time.perf_counter(), _cpu_jiffies()[0], sum(os.times()[:2])
        return self

    def __exit__(self, *exc):
        hz = os.sysconf("SC_CLK_TCK")
        wall = time.perf_counter() - self.t
        busy = (_cpu_jiffies()[0] - self.j) / hz
        self.cores = max(0.0, (busy - (sum(os.times()[:2]) - self.me)) / max(wall, 1e-9))
        return False


def real_inputs(n: int, npz: str | None):
    from c2ftp.benchmark import make_inputs
    return make_inputs(n, Path(npz) if npz else None)


def calls(a) -> dict:
    old_rt = baseline_module(a.baseline)
    targets = [int(t) for t in a.targets.split(",")]
    h_all, nb_all, m_all = real_inputs(max(targets), a.inputs)
    new_bundle = a.new_bundle or a.bundle
    preds = {"1.6_t1": old_rt.Predictor(a.bundle, steps=10, threads=1),
             "new_t1": Predictor(new_bundle, steps=10, threads=1),
             "new_t2": Predictor(new_bundle, steps=10, threads=2)}
    if new_bundle != a.bundle:  # this runtime on the baseline's graphs too: the graphs' share of the gain
        preds["new_t1_old_graphs"] = Predictor(a.bundle, steps=10, threads=1)
    variants = [k for k in preds if k != "1.6_t1"]
    out = {"machine": machine(), "bundle": str(a.bundle), "new_bundle": str(new_bundle), "tau": 10, "k": 20,
           "calls": a.calls, "busy": a.busy, "inputs": a.inputs, "scenes": {}}
    with busy(a.busy):
        for n in targets:
            h, nb, m = h_all[:n], nb_all[:n], m_all[:n]
            ref = preds["1.6_t1"].predict(h, nb, m)
            same, diff = {}, {}
            for k in variants:
                got = preds[k].predict(h, nb, m)
                same[k] = all(np.array_equal(getattr(got, f), getattr(ref, f))
                              for f in ("trajectories", "coarse", "mode_probs", "coarse_samples"))
                diff[k] = max(float(np.abs(getattr(got, f) - getattr(ref, f)).max())
                              for f in ("trajectories", "coarse", "mode_probs", "coarse_samples"))
            wall = {k: [] for k in preds}
            cpu = {k: [] for k in preds}
            splits = {k: [] for k in ("new_t1", "new_t2")}
            rounds = []
            for _ in range(3):
                for p in preds.values():
                    p.predict(h, nb, m)
            for _ in range(a.rounds):  # rounds of --calls interleaved calls; the others' load of each
                rw = {k: [] for k in preds}
                with OthersLoad() as load:
                    for _ in range(a.calls):
                        for k, p in preds.items():
                            c0, t0 = time.thread_time(), time.perf_counter()
                            r = p.predict(h, nb, m)
                            rw[k].append((time.perf_counter() - t0) * 1e3)
                            cpu[k].append((time.thread_time() - c0) * 1e3)
                            if k in splits:
                                splits[k].append(split_of(r.timing))
                for k in preds:
                    wall[k] += rw[k]
                rm = {k: statistics.median(v) for k, v in rw.items()}
                rounds.append({"others_cores": load.cores, "wall_ms": rm,
                               "ratio_to_1.6": {k: rm[k] / rm["1.6_t1"] for k in variants}})
            med = {k: statistics.median(v) for k, v in wall.items()}
            quiet = [r for r in rounds if r["others_cores"] <= a.quiet_below]
            row = {"wall_ms": med, "cpu_ms_calling_thread": {k: statistics.median(v) for k, v in cpu.items()},
                   "ratio_to_1.6": {k: med[k] / med["1.6_t1"] for k in variants},
                   "ratio_t2_to_t1": med["new_t2"] / med["new_t1"],
                   "cpu_ratio_t1_to_1.6": statistics.median(cpu["new_t1"]) / statistics.median(cpu["1.6_t1"]),
                   "split_ms": {k: {c: statistics.median([s[c] for s in v]) for c in v[0]} for k, v in splits.items()},
                   "rounds": rounds,
                   f"quiet_rounds (others <= {a.quiet_below} cores)": {
                       "n": len(quiet),
                       "ratio_to_1.6": {k: statistics.median([r["ratio_to_1.6"][k] for r in quiet]) for k in
                                        variants} if quiet else None},
                   "occupied_cells": np.bincount(m.sum(1)).tolist(), "bit_identical_to_1.6": same,
                   "max_abs_difference_to_1.6": diff}
            out["scenes"][str(n)] = row
            q = row[f"quiet_rounds (others <= {a.quiet_below} cores)"]
            print(f"{n:>3} targets: " + ", ".join(f"{k} {v:.2f} ms" for k, v in med.items())
                  + f"; new/1.6: t1 {row['ratio_to_1.6']['new_t1']:.3f}, t2 {row['ratio_to_1.6']['new_t2']:.3f}; "
                  f"t2/t1 {row['ratio_t2_to_t1']:.3f}; cpu t1/1.6 {row['cpu_ratio_t1_to_1.6']:.3f}; "
                  f"others' cores per round {[round(r['others_cores'], 2) for r in rounds]}; quiet {q}; "
                  f"same bits {same}, max abs difference {diff}", flush=True)
    out["machine"]["loadavg_after"] = os.getloadavg()
    return out


def replays(a) -> dict:
    from c2ftp.data.prepare import read_tracks
    from c2ftp.replay import replay
    old_rt = baseline_module(a.baseline)
    tracks = read_tracks("commonroad", [a.recording], show_progress=False)
    new_bundle = a.new_bundle or a.bundle
    configs = {"1.6_t1": (lambda: old_rt.Predictor(a.bundle, steps=10, threads=1), None),
               "new_t1": (lambda: Predictor(new_bundle, steps=10, threads=1), None),
               "new_t2": (lambda: Predictor(new_bundle, steps=10, threads=2), None),
               "new_t2_budget30": (lambda: Predictor(new_bundle, steps=10, threads=2), 30.0)}
    out = {"machine": machine(), "bundle": str(a.bundle), "new_bundle": str(new_bundle), "recording": a.recording,
           "rate_hz": 10.0,
           "cadence_hz": 10.0, "busy": a.busy, "rounds": a.rounds, "runs": {k: [] for k in configs}}
    with busy(a.busy):
        for rnd in range(a.rounds):
            for k, (make, budget) in configs.items():
                pred = make()
                with OthersLoad() as load:
                    rep = replay(tracks, pred, rate_hz=10.0, cadence_hz=10.0, duration_s=None, seed=0, show=False,
                                 budget_ms=budget)
                keep = {x: rep[x] for x in ("ticks", "tick_ms", "tick_ms_by_size", "objects_per_tick", "budget",
                                            "accuracy_5s")}
                keep["others_cores"] = load.cores
                out["runs"][k].append(keep)
                t = rep["tick_ms"]
                print(f"round {rnd} {k}: others' cores {load.cores:.2f}; ticks {rep['ticks']}, p50 {t['p50']:.1f} ms, "
                      f"p99 {t['p99']:.1f} ms, "
                      f"p99/p50 {t['p99'] / t['p50']:.2f}" + (f", budget {rep['budget']}" if budget else ""), flush=True)
    med = {k: {q: statistics.median([r["tick_ms"][q] for r in v]) for q in ("p50", "p99")} for k, v in out["runs"].items()}
    out["median_over_rounds"] = med
    base = med["1.6_t1"]["p99"]
    out["targets"] = {"p99_t2_over_1.6_t1_p99 (<= 0.5)": med["new_t2"]["p99"] / base,
                      "p99_over_p50_t2 (<= 1.5)": med["new_t2"]["p99"] / med["new_t2"]["p50"],
                      "p99_t2_budget30_ms (<= 30)": med["new_t2_budget30"]["p99"]}
    out["machine"]["loadavg_after"] = os.getloadavg()
    print(out["targets"])
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    sub = ap.add_subparsers(dest="what", required=True)
    for name in ("calls", "replay"):
        s = sub.add_parser(name)
        s.add_argument("--baseline", required=True, help="folder holding 1.6's runtime as c2ftp_runtime16")
        s.add_argument("--bundle", default=str(DEFAULT_BUNDLE))
        s.add_argument("--new-bundle", default=None, help="the bundle this runtime predicts with (default: "
                       "--bundle; calls: another one adds this runtime on --bundle's graphs as new_t1_old_graphs)")
        s.add_argument("--busy", action="store_true", help="a busy-loop process beside the measurement")
        s.add_argument("--json", default=None)
        if name == "calls":
            s.add_argument("--inputs", default=None, help="prepared .npz (e.g. data/metric/test.npz)")
            s.add_argument("--targets", default="1,32,64")
            s.add_argument("--calls", type=int, default=10, help="interleaved calls per round")
            s.add_argument("--rounds", type=int, default=6)
            s.add_argument("--quiet-below", type=float, default=0.3,
                           help="rounds whose other processes used at most this many cores are reported apart")
        else:
            s.add_argument("recording", help="a CommonRoad scenario file (the densest MONA-East one)")
            s.add_argument("--rounds", type=int, default=2)
    a = ap.parse_args()
    out = calls(a) if a.what == "calls" else replays(a)
    out["command"] = "python " + " ".join(sys.argv)
    if a.json:
        atomic_write_json(Path(a.json), out)


if __name__ == "__main__":
    main()
