"""Accuracy by history length: each test target's history cut to the last L seconds and filled
by the runtime's rule for short histories (c2ftp_runtime.resample.fill_history: constant
velocity back from the first covered second), beside constant velocity and the kinematic grid
on the same cut histories. Neighbours keep their full histories unless --neighbours (then every
neighbour is cut to the same length: a scene just come into view).

    python benchmarks/history_length.py --bundle runtime/c2ftp_runtime/bundles/c2ftp-edge \\
        --data data/metric/test.npz data/commonroad/test.npz data/mona/test.npz \\
        --grid-val data/metric/val.npz data/metric/val.npz data/mona/val.npz \\
        --lengths 0.4,1,2,3 --json models/edge/history_length.json
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from c2ftp.data.augment import truncate
from c2ftp.data.samples import SampleSet
from c2ftp.evaluation.cli import predict_bundle
from c2ftp.metrics.kinematic_grid import choose_grid, kinematic_grid, miss_rate
from c2ftp.metrics.trajectory import constant_velocity, min_ade_fde
from c2ftp_runtime.featurize import DEFAULT_SPEC
from c2ftp_runtime.io import atomic_write_json


def cut(s: SampleSet, length_s: float, neighbours: bool = False) -> SampleSet:
    """Targets' histories (and with ``neighbours`` every neighbour's too) cut to the last
    ``length_s`` and filled by the runtime's rule."""
    n = DEFAULT_SPEC.num_hist_steps
    m = int(round(length_s / DEFAULT_SPEC.dt_s)) + 1
    if m >= n:
        return s
    out = s.subset(np.arange(len(s)))
    out.hist = truncate(s.hist, np.full(len(s), m))
    if neighbours:
        b, c = s.nbrs_mask.shape
        out.nbrs = truncate(s.nbrs.reshape(b * c, n, 2), np.full(b * c, m)).reshape(s.nbrs.shape) \
            * s.nbrs_mask[..., None, None]
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--bundle", required=True)
    ap.add_argument("--data", nargs="+", required=True)
    ap.add_argument("--grid-val", nargs="+", required=True, help="one validation split per --data, for the grid")
    ap.add_argument("--lengths", default="0.4,1,2,3")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--neighbours", action="store_true", help="cut every neighbour's history too")
    ap.add_argument("--json", required=True)
    a = ap.parse_args(argv)
    if len(a.grid_val) != len(a.data):
        ap.error("give one --grid-val per --data")
    lengths = [float(v) for v in a.lengths.split(",")]
    rows = []
    print("| split | history | C2F-TP minADE / minFDE 5 s / MR | grid minFDE / MR | CV minFDE | C2F-TP / grid minFDE |")
    print("|---|---|---|---|---|---|")
    for d, gv in zip(a.data, a.grid_val):
        s = SampleSet.load(d)
        v = SampleSet.load(gv)
        grid_spec, _ = choose_grid(v.hist, v.fut, DEFAULT_SPEC.dt_s)
        for L in lengths:
            c = cut(s, L, a.neighbours)
            out = predict_bundle(a.bundle, c, steps=None, k=None, seed=a.seed, show=False, threads=1,
                                 plausibility=False)
            ade, fde = min_ade_fde(out["refined"], c.fut)
            g = kinematic_grid(c.hist, c.fut.shape[1], DEFAULT_SPEC.dt_s, grid_spec)
            g_ade, g_fde = min_ade_fde(g, c.fut)
            _, cv_fde = min_ade_fde(constant_velocity(c.hist, c.fut.shape[1])[:, None], c.fut)
            r = {"split": d, "history_s": L, "n": len(c), "minADE": ade, "minFDE": fde,
                 "mr_2m": miss_rate(out["refined"], c.fut), "grid_minFDE": g_fde, "grid_mr_2m": miss_rate(g, c.fut),
                 "cv_minFDE": cv_fde}
            rows.append(r)
            print(f"| {Path(d).parent.name} | {L:g} s | {ade[-1]:.3f} / {fde[-1]:.3f} / {100 * r['mr_2m']:.1f} % | "
                  f"{g_fde[-1]:.3f} / {100 * r['grid_mr_2m']:.1f} % | {cv_fde[-1]:.3f} | {fde[-1] / g_fde[-1]:.2f} |",
                  flush=True)
    atomic_write_json(Path(a.json), {"bundle": a.bundle, "seed": a.seed, "neighbours_cut": a.neighbours, "rows": rows})
    return 0


if __name__ == "__main__":
    sys.exit(main())
