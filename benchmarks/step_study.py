"""The paper's step study through the torch-free runtime: per split and per tau (0 = the coarse
samples the loop starts from), minADE / minFDE at 1-5 s, MR@2m and the jerk of the samples
beside the truth's, over sampling seeds; and the latency of one prediction at 1 and 32
targets (1 thread, median of --calls calls).

    python benchmarks/step_study.py --bundle runtime/c2ftp_runtime/bundles/c2ftp-edge \\
        --data data/metric/test.npz data/commonroad/test.npz data/mona/test.npz \\
        --taus 0,1,2,3,5,10,15 --seeds 0,1,2 --json models/edge/step_study.json \\
        --plot models/edge/step_study.png [--baseline OTHER_BUNDLE]

--baseline times another bundle beside it in the same run (latency only). Writes the JSON
(every number), markdown tables on stdout (--markdown FILE too: per tau, and refined / coarse by
horizon) and a plot of minFDE@5s, jerk and latency against tau.

    python benchmarks/step_study.py --bundle B --attach models/edge/step_study_1_8.json \\
        [--names metric/test=ngsim_metric,commonroad/test=commonroad,mona/test=mona]

writes a study's accuracy into the bundle's manifest metrics and its model card (the step study
by horizon per split).
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

from c2ftp.data.samples import SampleSet
from c2ftp.evaluation.cli import predict_bundle
from c2ftp.metrics.kinematic_grid import miss_rate
from c2ftp.metrics.trajectory import jerk, min_ade_fde
from c2ftp_runtime import Predictor
from c2ftp_runtime.io import atomic_write_bytes, atomic_write_json


def accuracy(bundle, s: SampleSet, taus, seeds, max_n=None) -> list[dict]:
    rows = []
    if max_n and len(s) > max_n:
        s = s.subset(np.sort(np.random.default_rng(0).choice(len(s), max_n, replace=False)))
    per = {t: [] for t in taus}
    for seed in seeds:
        for tau in taus:  # tau 0: the coarse samples (of any loop; they do not depend on tau)
            out = predict_bundle(bundle, s, steps=max(tau, 1), k=None, seed=seed, show=False, threads=1)
            samples = out["samples"] if tau == 0 else out["refined"]
            ade, fde = min_ade_fde(samples, s.fut)
            per[tau].append({"minADE": ade, "minFDE": fde, "mr_2m": miss_rate(samples, s.fut),
                             "jerk": float(jerk(samples).mean())})
    truth_jerk = float(jerk(s.fut).mean())
    for tau in taus:
        r = per[tau]
        rows.append({"tau": tau, "n": len(s), "seeds": list(seeds),
                     "minADE": np.mean([x["minADE"] for x in r], 0).tolist(),
                     "minFDE": np.mean([x["minFDE"] for x in r], 0).tolist(),
                     "minFDE5_per_seed": [x["minFDE"][-1] for x in r],
                     "minADE5_per_seed": [x["minADE"][-1] for x in r],
                     "mr_2m": float(np.mean([x["mr_2m"] for x in r])),
                     "jerk": float(np.mean([x["jerk"] for x in r])), "jerk_truth": truth_jerk})
    return rows


def latency(bundles: dict, taus, targets, calls: int, inputs) -> list[dict]:
    """Median ms per call, the bundles interleaved call by call (same machine state)."""
    rows = []
    for tau in [t for t in taus if t > 0]:
        preds = {name: Predictor(b, steps=tau, threads=1) for name, b in bundles.items()}
        for n in targets:
            h, nb, m = (x[:n] for x in inputs)
            for p in preds.values():
                for _ in range(3):
                    p.predict(h, nb, m)
            ts = {name: [] for name in preds}
            for _ in range(calls):
                for name, p in preds.items():
                    t0 = time.perf_counter()
                    p.predict(h, nb, m)
                    ts[name].append((time.perf_counter() - t0) * 1e3)
            rows.append({"tau": tau, "targets": n, **{f"{name}_ms": float(np.median(v)) for name, v in ts.items()}})
    return rows


def by_horizon(acc: dict) -> str:
    """Per split, each tau's minADE and minFDE at 1-5 s over the coarse samples' (tau 0): the
    model card's table (export/model_card.py step_study_table)."""
    from c2ftp_export.model_card import step_study_table
    out = []
    for split, rows in acc.items():
        table = step_study_table(rows)
        if table:
            out += [f"**{split}** by horizon (n = {rows[0]['n']}, seeds {rows[0]['seeds']}): refined / coarse", "",
                    *table, ""]
    return "\n".join(out)


def attach(bundle: str, study: Path, names: str) -> None:
    """--attach: a step study's accuracy into the bundle's manifest metrics and model card
    (export.rewrite.attach_metrics), under the names given as STUDY_SPLIT=METRICS_SPLIT pairs."""
    import json

    from c2ftp_export.rewrite import attach_metrics
    acc = json.loads(study.read_text())["accuracy"]
    pairs = dict(x.split("=", 1) for x in names.split(",") if x)
    unknown = sorted(set(pairs) - set(acc))
    if unknown:
        raise SystemExit(f"--names: {unknown} not in {study} (its splits: {sorted(acc)})")
    extra = {dst: {"step_study": {"seeds": acc[src][0]["seeds"], "n": acc[src][0]["n"], "source": str(study),
                                  "rows": [{k: r[k] for k in ("tau", "minADE", "minFDE", "mr_2m", "jerk")}
                                           for r in acc[src]]}} for src, dst in pairs.items()}
    attach_metrics(bundle, extra)
    print(f"attached the step study of {sorted(pairs)} to {bundle} (manifest metrics, MODEL_CARD.md)")


def markdown(acc: dict, lat: list[dict]) -> str:
    out = []
    for split, rows in acc.items():
        out += [f"**{split}** (n = {rows[0]['n']}, seeds {rows[0]['seeds']}, truth jerk {rows[0]['jerk_truth']:.4f})", "",
                "| tau | minADE 1/2/3/4/5 s | minFDE 5 s | vs coarse (ADE / FDE 5 s) | MR@2m | jerk |",
                "|---|---|---|---|---|---|"]
        base = next((r for r in rows if r["tau"] == 0), None)
        for r in rows:
            rel = (f"{r['minADE'][-1] / base['minADE'][-1]:.3f} / {r['minFDE'][-1] / base['minFDE'][-1]:.3f}"
                   if base else "")
            out.append(f"| {r['tau'] or '0 (coarse)'} | " + " / ".join(f"{v:.3f}" for v in r["minADE"]) +
                       f" | {r['minFDE'][-1]:.3f} | {rel} | {100 * r['mr_2m']:.1f} % | {r['jerk']:.4f} |")
        out.append("")
    if lat:
        names = [k[:-3] for k in lat[0] if k.endswith("_ms")]
        out += ["| tau | targets | " + " | ".join(f"{n} ms" for n in names) + " |",
                "|---|---|" + "---|" * len(names)]
        for r in lat:
            out.append(f"| {r['tau']} | {r['targets']} | " + " | ".join(f"{r[n + '_ms']:.2f}" for n in names) + " |")
    return "\n".join(out)


def plot(path: Path, acc: dict, lat: list[dict]) -> None:
    import io

    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(1, 3, figsize=(13, 3.6))
    for split, rows in acc.items():
        taus = [r["tau"] for r in rows]
        ax[0].plot(taus, [r["minFDE"][-1] for r in rows], "o-", label=split)
        ax[1].plot(taus, [r["jerk"] for r in rows], "o-", label=split)
        ax[1].axhline(rows[0]["jerk_truth"], ls=":", lw=0.8, color=ax[1].lines[-1].get_color())
    ax[0].set(xlabel="tau (0: coarse samples)", ylabel="minFDE@5s (m)", title="error against tau")
    ax[1].set(xlabel="tau", ylabel="jerk (m/step^3)", title="roughness (dotted: truth)")
    if lat:
        names = [k[:-3] for k in lat[0] if k.endswith("_ms")]
        for n in sorted({r["targets"] for r in lat}):
            for name in names:
                rr = [r for r in lat if r["targets"] == n]
                ax[2].plot([r["tau"] for r in rr], [r[name + "_ms"] for r in rr], "o-", label=f"{name}, {n} targets")
        ax[2].set(xlabel="tau", ylabel="ms per call (1 thread)", title="latency", yscale="log")
    for a in ax:
        a.grid(alpha=0.3)
        a.legend(fontsize=7)
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110)
    plt.close(fig)
    atomic_write_bytes(path, buf.getvalue())


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--bundle", required=True)
    ap.add_argument("--baseline", default=None, help="another bundle timed beside it (latency)")
    ap.add_argument("--data", nargs="+", default=None, help="prepared splits (.npz); required unless --attach")
    ap.add_argument("--taus", default="0,1,2,3,5,10,15")
    ap.add_argument("--seeds", default="0,1,2")
    ap.add_argument("--max-n", type=int, default=None, help="a seeded subset of at most this many samples per split")
    ap.add_argument("--targets", default="1,32")
    ap.add_argument("--calls", type=int, default=30)
    ap.add_argument("--json", default=None, help="the study's JSON (required unless --attach)")
    ap.add_argument("--plot", default=None)
    ap.add_argument("--markdown", default=None)
    ap.add_argument("--attach", default=None, metavar="JSON", help="write this step study's accuracy into --bundle's "
                    "manifest metrics and model card (with --names) and stop")
    ap.add_argument("--names", default="metric/test=ngsim_metric,commonroad/test=commonroad,mona/test=mona",
                    help="for --attach: STUDY_SPLIT=METRICS_SPLIT pairs")
    ap.add_argument("--latency-from", default=None,
                    help="a step-study JSON whose accuracy to keep: time the latency only (on a quiet machine)")
    a = ap.parse_args(argv)
    if a.attach:
        attach(a.bundle, Path(a.attach), a.names)
        return 0
    if not a.data or not a.json:
        ap.error("--data and --json are required (unless --attach)")
    taus = [int(t) for t in a.taus.split(",")]
    seeds = [int(s) for s in a.seeds.split(",")]
    acc = {}
    if a.latency_from:
        import json
        acc = json.loads(Path(a.latency_from).read_text())["accuracy"]
    for d in ([] if a.latency_from else a.data):
        name = f"{Path(d).parent.name}/{Path(d).stem}"
        acc[name] = accuracy(a.bundle, SampleSet.load(d), taus, seeds, a.max_n)
        print(f"{name}: done", file=sys.stderr, flush=True)
    s0 = SampleSet.load(a.data[0])
    targets = [int(t) for t in a.targets.split(",")]
    bundles = {"bundle": a.bundle} | ({"baseline": a.baseline} if a.baseline else {})
    lat = latency(bundles, taus, targets, a.calls, (s0.hist, s0.nbrs, s0.nbrs_mask)) if a.calls else []
    from c2ftp_runtime.manifest import load_manifest
    sha = {r: g["sha256"] for r, g in load_manifest(a.bundle).graphs.items()}
    atomic_write_json(Path(a.json), {"bundle": a.bundle, "graphs_sha256": sha, "baseline": a.baseline,
                                     "accuracy": acc, "latency": lat})
    md = markdown(acc, lat) + "\n\n" + by_horizon(acc)
    print(md)
    if a.markdown:
        atomic_write_bytes(Path(a.markdown), (md + "\n").encode())
    if a.plot:
        plot(Path(a.plot), acc, lat)
    return 0


if __name__ == "__main__":
    sys.exit(main())
