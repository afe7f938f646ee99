"""Recipe pilots on validation, per domain (issue 22, item 2): each run directory's coarse
module (joint.pt, else coarse.pt) with a denoiser (the run's, else --denoiser-from's refine.pt
/ denoiser.pt) through the runtime's sample chain (c2ftp.evaluation.cli.predict_checkpoint),
scored on --max validation samples of every domain (a seeded random subset, the same for
every run), and optionally on the same
samples with the history cut to --short-s seconds (the runtime's short-history fill).

    python -m lab.recipe.study --runs runs/pilot_base runs/pilot_mirror \\
        --denoiser-from models/edge --json runs/pilots.json

Columns: coarse samples' and refined minADE / minFDE @ 5 s and MR@2m, lateral accuracy and
recall of left / right lane changes of the most probable lateral maneuver, top-label ECE of
the 6 mode probabilities, mean jerk (m per step^3) of the coarse and the refined samples.
"""
from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

import numpy as np

from c2ftp.data.samples import SampleSet
from c2ftp.evaluation.cli import predict_checkpoint
from c2ftp.metrics.kinematic_grid import miss_rate
from c2ftp.metrics.trajectory import calibration_error, jerk, maneuver_accuracy, min_ade_fde
from c2ftp_runtime.io import atomic_write_json
from lab.common import DOMAINS, run_with_denoiser, val_subsets

def score(out: dict, s: SampleSet) -> dict:
    ade, fde = min_ade_fde(out["refined"], s.fut)
    c_ade, c_fde = min_ade_fde(out["samples"], s.fut)
    man = maneuver_accuracy(out["probs"], s.lat, s.lon)
    return {"n": len(s), "minADE": float(ade[-1]), "minFDE": float(fde[-1]), "MR": miss_rate(out["refined"], s.fut),
            "coarse_minADE": float(c_ade[-1]), "coarse_minFDE": float(c_fde[-1]),
            "coarse_MR": miss_rate(out["samples"], s.fut), "lat_acc": man["lat"],
            "recall_left": man["lat_recall_left"], "recall_right": man["lat_recall_right"],
            "ece": calibration_error(out["probs"], s.lat * 2 + s.lon),
            "jerk": float(jerk(out["refined"]).mean()), "coarse_jerk": float(jerk(out["samples"]).mean()),
            "truth_jerk": float(jerk(s.fut).mean())}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--runs", nargs="+", required=True)
    ap.add_argument("--denoiser-from", default="models/edge")
    ap.add_argument("--max", type=int, default=3000)
    ap.add_argument("--steps", type=int, default=10)
    ap.add_argument("--short-s", type=float, default=0.0, help="also score with histories cut to this (0: no)")
    ap.add_argument("--json", required=True)
    a = ap.parse_args(argv)
    sets = val_subsets(a.max)
    if a.short_s:
        from benchmarks.history_length import cut
        for name in list(sets):
            sets[f"{name}@{a.short_s:g}s"] = cut(sets[name], a.short_s)
    rows = []
    print("| run | split | coarse minADE / minFDE / MR | refined minADE / minFDE / MR | lat acc | recall L / R | ECE | jerk coarse / refined |")
    print("|---|---|---|---|---|---|---|---|")
    with tempfile.TemporaryDirectory() as tmp:
        for run in a.runs:
            d = run_with_denoiser(Path(run), Path(a.denoiser_from), Path(tmp))
            for name, s in sets.items():
                r = dict(score(predict_checkpoint(d, s, a.steps, 20, seed=0, show=False), s), run=run, split=name)
                rows.append(r)
                print(f"| {Path(run).name} | {name} | {r['coarse_minADE']:.3f} / {r['coarse_minFDE']:.3f} / "
                      f"{100 * r['coarse_MR']:.1f} % | {r['minADE']:.3f} / {r['minFDE']:.3f} / {100 * r['MR']:.1f} % | "
                      f"{100 * r['lat_acc']:.1f} % | {100 * (r['recall_left'] or 0):.0f} / "
                      f"{100 * (r['recall_right'] or 0):.0f} % | {r['ece']:.3f} | "
                      f"{r['coarse_jerk']:.3f} / {r['jerk']:.3f} |", flush=True)
    atomic_write_json(Path(a.json), {"runs": a.runs, "max": a.max, "steps": a.steps, "rows": rows})
    return 0


if __name__ == "__main__":
    sys.exit(main())
