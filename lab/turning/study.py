"""The turning study: coarse-stage runs (a kinematic base for the decoder's means, bent scenes in
training) scored by their coarse samples on the validation splits by motion class, on the
same splits bent (c2ftp.evaluation.turn_mix.bent_copy) and on the synthetic turning scenes.

    python -m lab.turning.study --runs runs/pilot_cv_plain runs/pilot_ctra_bend ... --json lab/turning/results.json

Each run holds a coarse.pt (the coarse stage only); the samples are the runtime's (by
probability, Latin hypercube, sampling seed 0) and need no denoiser (steps are not scored).
"""
from __future__ import annotations

import argparse
import json
import tempfile
from pathlib import Path

import numpy as np

from c2ftp.data.samples import SampleSet
from c2ftp.data.turning import turning_set
from c2ftp.evaluation.cli import predict_checkpoint
from c2ftp.evaluation.turn_mix import bent_copy
from c2ftp.metrics.kinematic_grid import CtraSpec, ctra_grid, miss_rate
from c2ftp.metrics.motion import CLASSES, motion_classes
from c2ftp.metrics.trajectory import jerk, min_ade_fde
from lab.common import DOMAINS, run_with_denoiser


def score(samples, s: SampleSet) -> dict:
    cls = motion_classes(s.hist, s.fut)
    out = {}
    for i, c in enumerate(CLASSES + ("all",)):
        sel = np.ones(len(s), bool) if c == "all" else cls == i
        if sel.sum() < 5:
            continue
        ade, fde = min_ade_fde(samples[sel], s.fut[sel])
        out[c] = {"n": int(sel.sum()), "minADE": ade, "minFDE": fde, "MR": miss_rate(samples[sel], s.fut[sel]),
                  "jerk": float(jerk(samples[sel]).mean())}
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--runs", nargs="+", required=True)
    ap.add_argument("--json", required=True)
    a = ap.parse_args(argv)
    sets = {}
    for name, path in DOMAINS.items():
        s = SampleSet.load(path)
        sets[f"{name} val"] = s
        if name != "commonroad":
            sets[f"{name} val bent"] = bent_copy(s)
    sets["synthetic turns"] = turning_set()[0]
    rep = {"ctra_issue": {n: score(ctra_grid(s.hist, 25, 0.2, CtraSpec()), s) for n, s in sets.items()}}
    with tempfile.TemporaryDirectory() as tmp:
        for run in a.runs:
            d = run_with_denoiser(Path(run), Path("models/edge"), Path(tmp))
            rep[Path(run).name] = {}
            for n, s in sets.items():
                out = predict_checkpoint(d, s, steps=1, k=20, seed=0, show=False, placement="by_probability",
                                         noise="latin_hypercube")
                rep[Path(run).name][n] = score(out["samples"], s)
            print(Path(run).name, " | ".join(f"{n}: " + " ".join(f"{c} {v['minFDE'][-1]:.2f}/{v['MR']:.2f}"
                                                               for c, v in r.items() if c != "all")
                                           for n, r in rep[Path(run).name].items()), flush=True)
    Path(a.json).write_text(json.dumps(rep, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
