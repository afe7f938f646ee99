"""What the map gives a turning car: samples along the lanes a target can drive into.

Issue 37's pilots found the turns the model misses begin after the prediction time (MONA's
turning windows: median yaw rate now 0.011 rad/s), so no history-based prior can see them. The
cue is the map. For every MONA window (val and test) this pilot rebuilds the target in its scene
(now the product's c2ftp.evaluation.scene_lanes, which this pilot's lookup became; the .txt is
from the pilot's own lookup, which skipped windows slower than 1 m/s over the last second, as
the runtime's moving gate does) and asks the scene's c2ftp.data.commonroad.LaneMap for its lane paths (the lanelet containing it
whose centre line runs closest to its heading, then every successor branch 80 m), and rolls the target out along each branch's centre line at its current speed and at a
braking profile (arc lengths v t + a t^2 / 2, a in PROFILES_MPS2, never backwards). Those rollouts,
in the target frame, replace the last m of the shipped bundle's K = 20 samples (the runtime's
rule, c2ftp_runtime/lane_paths.py, which this pilot's first version became; default tau,
sampling seeds 0-2) when it fires:

    "curving": some path turns by >= CURVE_RAD over the reach (the runtime's default)
    "always":  every moving target (min_turn_rad 0)

minFDE / minADE at 5 s and MR by motion class against the runtime alone (printed; nothing in the
product reads this).

    python -m lab.turning.map_paths_pilot [--split val|test|both] [--m 8] [--profiles 0,-1,-2,-3] \
        > lab/turning/map_paths_pilot.txt

The defaults were chosen on val among (m, profiles) = (6, 0/-1.5), (6, 0/-1.5/-3), (4, 0/-2),
(8, 0/-1/-2/-3) by the turning windows' minFDE at 5 s (4.81 / 4.83 / 6.08 / 3.53 m with "curving");
the rollouts take the paths in order, each at every profile, so m = 8 covers two paths.
"""
from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from c2ftp.data.samples import SampleSet
from c2ftp.evaluation.scene_lanes import window_lane_paths
from c2ftp.metrics.kinematic_grid import miss_rate
from c2ftp.metrics.motion import CLASSES, motion_classes
from c2ftp.metrics.trajectory import min_ade_fde
from c2ftp_runtime import DEFAULT_BUNDLE, LanePathMix, Predictor

SCENES = Path("../shared/data/mona/east")
PROFILES_MPS2 = (0.0, -1.0, -2.0, -3.0)
CURVE_RAD = 0.3


def score(traj, s, cls):
    rows = {}
    for ci, c in enumerate(CLASSES + ("all",)):
        sel = np.ones(len(s), bool) if c == "all" else cls == ci
        if sel.sum() < 5:
            continue
        ade, fde = min_ade_fde(traj[sel], s.fut[sel])
        rows[c] = (int(sel.sum()), ade[-1], fde[0], fde[-1], miss_rate(traj[sel], s.fut[sel]))
    return rows


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--split", default="both", choices=("val", "test", "both"))
    ap.add_argument("--m", type=int, default=8, help="samples of K given to the map rollouts")
    ap.add_argument("--profiles", default="0,-1,-2,-3", help="accelerations m/s^2 of the rollouts along each path")
    a = ap.parse_args(argv)
    global PROFILES_MPS2
    PROFILES_MPS2 = tuple(float(v) for v in a.profiles.split(","))
    p = Predictor(DEFAULT_BUNDLE, threads=1)
    splits = ("val", "test") if a.split == "both" else (a.split,)
    for split in splits:
        s = SampleSet.load(f"data/mona/{split}.npz")
        paths, info = window_lane_paths(s, [SCENES])
        cls = motion_classes(s.hist, s.fut)
        print(f"\nMONA {split}: {info}")
        for ci, c in enumerate(CLASSES):
            sel = cls == ci
            n_paths = [len(q) for q, m_ in zip(paths, sel) if m_ and q]
            print(f"  {c}: {int(sel.sum())} windows, {len(n_paths)} with paths, branching "
                  f"{np.mean(np.array(n_paths) >= 2) if n_paths else 0:.2f}")
        rules = {"curving": CURVE_RAD, "always": 0.0}  # min_turn_rad of the runtime's rule 2
        base_rows, rule_rows = [], {r: [] for r in rules}
        lane = lambda turn: Predictor(DEFAULT_BUNDLE, threads=1, lane_path_mix=LanePathMix(  # noqa: E731
            share=a.m / p.k, min_turn_rad=turn, accels_mps2=PROFILES_MPS2))
        preds = {r: lane(turn) for r, turn in rules.items()}
        for seed in (0, 1, 2):
            base_rows.append(score(p.predict(s.hist, s.nbrs, s.nbrs_mask, seed=seed).trajectories, s, cls))
            for r, q in preds.items():
                out = q.predict(s.hist, s.nbrs, s.nbrs_mask, seed=seed, lane_paths=paths)
                rule_rows[r].append(score(out.trajectories, s, cls))
        print(f"  minADE@5s / minFDE@1s / minFDE@5s / MR (mean over sampling seeds 0-2), m = {a.m}, "
              f"profiles {PROFILES_MPS2} m/s^2")
        for name, rows in [("runtime (shipped)", base_rows)] + [(f"+ lane paths, {r}", v) for r, v in rule_rows.items()]:
            cells = []
            for c in CLASSES + ("all",):
                if c not in rows[0]:
                    continue
                v = np.mean([[r_[c][k] for k in range(1, 5)] for r_ in rows], 0)
                cells.append(f"{c} ({rows[0][c][0]}) {v[0]:.3f} / {v[1]:.3f} / {v[2]:.3f} / {100 * v[3]:.1f} %")
            print(f"  {name:26s} " + " | ".join(cells), flush=True)


if __name__ == "__main__":
    main()
