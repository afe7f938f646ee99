"""Pilot table of the fine stage on validation splits (torch, the runtime's sample chain):
refined samples beside the coarse samples they start from, per domain, tau and variant.

    python -m lab.refine.study --run models/edge --basis 0,4,8,12 --taus 1,3,10,15 \
        --data data/metric data/commonroad data/mona [--refine runs/x/refine.pt] [--n 1000]

A variant is a denoiser checkpoint (stage 1 or refine.pt) with a DCT basis r applied to its
eps (r = 0: none). Prints a markdown table; --json writes it."""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
import torch

from c2ftp.data.batches import Batch, load_split
from c2ftp.io import atomic_write_json
from c2ftp.modules.denoiser import basis_projection, flat_projection
from c2ftp.training import checkpoint
from c2ftp.training.objectives import RefineObjective, jerk


def table(run, refine, bases, taus, data, n, seed, kind="dct"):
    coarse, den, _ = checkpoint.load_run(run)
    if refine:
        den, _ = checkpoint.build_model(checkpoint.load(refine))
    rows = []
    for d in data:
        v = Batch.from_samples(load_split([d], "val"))
        v = v.index(slice(0, min(n, len(v))))
        obj = RefineObjective(coarse, den, 20, (10,), "by_probability", "latin_hypercube")
        with torch.no_grad():
            s = obj.coarse_samples(v.hist, v.nbrs, v.nbrs_mask, seed)
            c = obj.losses(s, v.fut)
            rows.append({"data": d, "variant": "coarse samples", "tau": 0, **{k: float(x) for k, x in c.items()},
                         "jerk_truth": float(jerk(v.fut).mean())})
            chi = den.context(v.hist, v.nbrs, v.nbrs_mask)
            keep = den.eps_proj
            for r in bases:
                den.eps_proj = flat_projection(basis_projection(25, r, kind)) if r else keep
                for tau in taus:
                    t = obj.losses(den.refine(s, chi, tau), v.fut)
                    rows.append({"data": d, "variant": f"{kind} basis {r}" if r else "as trained", "tau": tau,
                                 **{k: float(x) for k, x in t.items()}})
            den.eps_proj = keep
    return rows


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--run", default="models/edge")
    ap.add_argument("--refine", default=None, help="a refine.pt to use as the denoiser")
    ap.add_argument("--basis", default="0")
    ap.add_argument("--basis-kind", default="dct", choices=["dct", "poly"])
    ap.add_argument("--taus", default="1,3,10,15")
    ap.add_argument("--data", nargs="+", default=["data/metric", "data/commonroad", "data/mona"])
    ap.add_argument("--n", type=int, default=1000)
    ap.add_argument("--seed", type=int, default=7)
    ap.add_argument("--json", default=None)
    a = ap.parse_args(argv)
    torch.set_num_threads(1)
    rows = table(a.run, a.refine, [int(b) for b in a.basis.split(",")], [int(t) for t in a.taus.split(",")],
                 a.data, a.n, a.seed, a.basis_kind)
    print("| val split | variant | tau | minADE 5 s | minFDE 5 s | mean ADE | jerk |")
    print("|---|---|---|---|---|---|---|")
    for r in rows:
        print(f"| {Path(r['data']).name} | {r['variant']} | {r['tau']} | {r['min_ade']:.3f} | {r['min_fde']:.3f} | "
              f"{r['mean_ade']:.3f} | {r['jerk']:.4f}" + (f" (truth {r['jerk_truth']:.4f})" if "jerk_truth" in r else "")
              + " |")
    if a.json:
        atomic_write_json(Path(a.json), rows)


if __name__ == "__main__":
    sys.exit(main())
