"""Bundles side by side: whole predictions through this runtime, the bundles taking turns in one
process (per number of targets and threads: every bundle and tau warmed up with 3 calls, then
--rounds rounds in which each runs one untimed call and a block of --calls timed calls in
turn), so that a slow stretch of a shared machine falls on all of them alike. Blocks, not call
by call: variants alternating call by call evict each other's weights from the caches (one
target took 4.9 ms so against 3.0 ms in blocks of 10 here), which a deployed bundle does not.

    python benchmarks/bundle_latency.py --bundle 1.6=runtime/tests/fixtures/c2ftp-edge-1.6@10 \
        --bundle 1.8=runtime/c2ftp_runtime/bundles/c2ftp-edge@5,10 --targets 1,32,64 --threads 1,2 \
        --calls 10 --rounds 6 --inputs data/metric/test.npz [--busy] --json benchmarks/results/latency_1_8.json

--bundle NAME=DIR@TAUS (repeatable; the first is the reference of the ratios, at its first tau).
The summary: per configuration the median over rounds of each round's median wall time (and of
its split: coarse / context / estimator / numpy, c2ftp_runtime.cli.split_of), and its ratio to
the reference at the same targets and threads. ``--busy``: a busy-loop process beside the
measurement (c2ftp.benchmark.busy_core).
"""
from __future__ import annotations

import argparse
import os
import statistics
import sys
import time
from pathlib import Path

from c2ftp.benchmark import busy_core, machine_info
from c2ftp_runtime import Predictor
from c2ftp_runtime.cli import SPLIT, load_samples, positive_int_list, split_of
from c2ftp_runtime.synthetic import scene_inputs
from c2ftp_runtime.io import atomic_write_json


def bundle_arg(text: str) -> tuple[str, Path, list[int]]:
    name, eq, rest = text.partition("=")
    path, at, taus = rest.partition("@")
    try:
        tau_list = [int(t) for t in taus.split(",")] if at else []
    except ValueError:
        tau_list = []
    if not (eq and name and path and tau_list and all(t >= 1 for t in tau_list)):
        raise argparse.ArgumentTypeError(f"--bundle {text!r}; expected NAME=DIR@TAUS, e.g. 1.6=path/to/bundle@10 "
                                         "or 1.8=path@5,10")
    if not (Path(path) / "manifest.json").is_file():
        raise argparse.ArgumentTypeError(f"--bundle {text!r}: {path} holds no manifest.json (expected a bundle directory)")
    return name, Path(path), tau_list


def measure(variants: dict, inputs, targets: int, calls: int, rounds: int) -> list[dict]:
    """{name: Predictor} -> per round {name: {"p50_ms", "split_ms"}}: the median wall time and
    split of each variant's block of ``calls`` timed calls (after one untimed call), in turn."""
    h, nb, m = (x[:targets] for x in inputs)
    for p in variants.values():
        for _ in range(3):
            p.predict(h, nb, m)
    out = []
    for _ in range(rounds):
        ms = {k: [] for k in variants}
        splits = {k: [] for k in variants}
        for k, p in variants.items():
            p.predict(h, nb, m)  # its weights back in the caches
            for _ in range(calls):
                t0 = time.perf_counter()
                r = p.predict(h, nb, m)
                ms[k].append((time.perf_counter() - t0) * 1e3)
                splits[k].append(split_of(r.timing))
        out.append({k: {"p50_ms": statistics.median(ms[k]),
                        "split_ms": {c: statistics.median(s[c] for s in splits[k]) for c in SPLIT}} for k in variants})
    return out


def summarise(rows: list[dict]) -> list[dict]:
    """[{bundle, tau, threads, targets, rounds: [{"p50_ms", "split_ms"}]}] -> each row with the
    rounds' median p50 and split, and its ratio to the first row's (bundle, tau) at the same
    targets and threads."""
    out = []
    for r in rows:
        rs = r["rounds"]
        out.append({**{k: r[k] for k in ("bundle", "tau", "threads", "targets")},
                    "p50_ms": statistics.median(x["p50_ms"] for x in rs),
                    "per_round_p50_ms": [x["p50_ms"] for x in rs],
                    "split_ms": {c: statistics.median(x["split_ms"][c] for x in rs) for c in SPLIT}})
    ref = (out[0]["bundle"], out[0]["tau"])
    base = {(r["threads"], r["targets"]): r["p50_ms"] for r in out if (r["bundle"], r["tau"]) == ref}
    for r in out:
        key = (r["threads"], r["targets"])
        r["ratio_to_reference"] = r["p50_ms"] / base[key] if key in base else None
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--bundle", action="append", type=bundle_arg, required=True, help="NAME=DIR@TAUS (repeatable)")
    ap.add_argument("--targets", type=positive_int_list, default=[1, 32, 64])
    ap.add_argument("--threads", type=positive_int_list, default=[1, 2])
    ap.add_argument("--calls", type=int, default=10, help="calls of each variant per round")
    ap.add_argument("--rounds", type=int, default=6)
    ap.add_argument("--inputs", default=None, help="prepared .npz to draw the targets from (default: synthetic)")
    ap.add_argument("--busy", action="store_true", help="a busy-loop process beside the measurement")
    ap.add_argument("--json", default=None)
    a = ap.parse_args(argv)
    inputs = load_samples(Path(a.inputs)) if a.inputs else None
    load0 = os.getloadavg()
    if inputs is None:
        inputs = scene_inputs(max(a.targets), seed=0)
    found = []
    with busy_core(a.busy):
        for th in a.threads:
            variants = {(name, tau): Predictor(path, steps=tau, threads=th) for name, path, taus in a.bundle for tau in taus}
            for b in a.targets:
                got = measure(variants, inputs, b, a.calls, a.rounds)
                for (name, tau) in variants:
                    found.append({"bundle": name, "tau": tau, "threads": th, "targets": b,
                                  "rounds": [g[(name, tau)] for g in got]})
                print(f"threads {th}, {b} targets done", flush=True)
    rows = summarise(found)
    ref = a.bundle[0]
    print(f"median over {a.rounds} rounds of each round's median (ms), ratio to {ref[0]} at tau {ref[2][0]}")
    print("| bundle | tau | threads | targets | p50 ms | ratio | coarse | context | estimator | numpy |\n"
          "|---|---|---|---|---|---|---|---|---|---|")
    for r in sorted(rows, key=lambda r: (r["threads"], r["targets"], r["bundle"], r["tau"])):
        sp = " | ".join(f"{r['split_ms'][k]:.2f}" for k in SPLIT)
        print(f"| {r['bundle']} | {r['tau']} | {r['threads']} | {r['targets']} | {r['p50_ms']:.2f} | "
              f"{r['ratio_to_reference']:.3f} | {sp} |")
    if a.json:
        atomic_write_json(Path(a.json), {
            "what": __doc__.split("\n\n")[0].replace("\n", " "), "machine": {**machine_info(), "loadavg_before": load0},
            "busy": a.busy,
            "loadavg_after": os.getloadavg(), "inputs": a.inputs, "calls": a.calls, "rounds": a.rounds,
            "bundles": {n: {"dir": str(p), "taus": t} for n, p, t in a.bundle}, "summary": rows})
    return 0


if __name__ == "__main__":
    sys.exit(main())
