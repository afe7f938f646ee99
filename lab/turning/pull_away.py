"""Cars that pull away into a turn: the lane paths' rule for targets below the moving gate.

35 of MONA test's 130 turning windows start below c2ftp_runtime.domain.MOVING_MPS (2 m/s: a car
at a stop line that then turns); the lane paths' first rule left them alone. This script (1) takes
the pull-away accelerations from MONA's *training* windows that start below the gate and drive
off (> 5 m in 5 s): the constant acceleration a = 2 (arc_5s - v T) / T^2 that reaches each one's
5 s arc length, its quartiles and 90th percentile (validation holds no slow turning window, so
nothing there to choose on); (2) scores the runtime with lane paths (each
window's own scene, c2ftp.evaluation.scene_lanes) without and with the pull-away rollouts on
every window below the gate, by motion class, train and test, sampling seeds 0-2.

    python -m lab.turning.pull_away > lab/turning/pull_away.txt
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from c2ftp.data.samples import SampleSet
from c2ftp.evaluation.scene_lanes import window_lane_paths
from c2ftp.metrics.kinematic_grid import miss_rate
from c2ftp.metrics.motion import CLASSES, motion_classes
from c2ftp.metrics.trajectory import min_ade_fde
from c2ftp_runtime import DEFAULT_BUNDLE, LanePathMix, Predictor
from c2ftp_runtime.domain import MOVING_MPS, motion_now

SCENES = Path("../shared/data/mona/east")
DT = 0.2


def arc_length(fut: np.ndarray) -> np.ndarray:
    """[N, T, 2] futures (from the origin) -> [N, T] arc length driven by each step."""
    seg = np.diff(np.concatenate([np.zeros_like(fut[:, :1]), fut], 1), axis=1)
    return np.cumsum(np.hypot(seg[..., 0], seg[..., 1]), axis=1)


def main() -> None:
    train = SampleSet.load("data/mona/train.npz")
    v = motion_now(train.hist, DT)["speed"]
    arc = arc_length(train.fut)[:, -1]
    t_f = train.fut.shape[1] * DT
    off = (v < MOVING_MPS) & (arc > 5.0)
    a = 2.0 * (arc[off] - v[off] * t_f) / t_f ** 2
    q = np.percentile(a, [10, 25, 50, 75, 90])
    print(f"MONA train: {int((v < MOVING_MPS).sum())} windows below {MOVING_MPS} m/s now, {int(off.sum())} drive "
          f"off (> 5 m in {t_f:g} s); their constant accelerations, percentiles 10/25/50/75/90: "
          + " / ".join(f"{x:.2f}" for x in q) + " m/s^2")
    shipped = LanePathMix().pull_away_mps2
    print(f"shipped pull_away_mps2 {shipped} (quartiles and the 90th percentile, rounded)")
    preds = {"lane paths, no pull-away": Predictor(DEFAULT_BUNDLE, threads=1, lane_path_mix=LanePathMix(pull_away_mps2=())),
             "lane paths + pull-away": Predictor(DEFAULT_BUNDLE, threads=1)}
    for split in ("train", "test"):
        s = SampleSet.load(f"data/mona/{split}.npz")
        slow = np.flatnonzero(motion_now(s.hist, DT)["speed"] < MOVING_MPS)
        s = s.subset(slow)
        paths, info = window_lane_paths(s, [SCENES])
        cls = motion_classes(s.hist, s.fut, DT)
        print(f"\nMONA {split}, the {len(s)} windows below {MOVING_MPS} m/s now: {info}; classes "
              + ", ".join(f"{c} {int((cls == i).sum())}" for i, c in enumerate(CLASSES)))
        print("  minADE@5s / minFDE@1s / minFDE@5s / MR@2m, mean of sampling seeds 0-2; lane-path samples per window")
        for name, p in preds.items():
            rows = {c: [] for c in CLASSES + ("all",)}
            fired = 0
            for seed in (0, 1, 2):
                out = p.predict(s.hist, s.nbrs, s.nbrs_mask, seed=seed, lane_paths=paths)
                fired = out.lane_path_samples
                for ci, c in enumerate(CLASSES + ("all",)):
                    sel = np.ones(len(s), bool) if c == "all" else cls == ci
                    if sel.sum():
                        ade, fde = min_ade_fde(out.trajectories[sel], s.fut[sel])
                        rows[c].append((ade[-1], fde[0], fde[-1], miss_rate(out.trajectories[sel], s.fut[sel])))
            cells = [f"{c} ({int((np.ones(len(s), bool) if c == 'all' else cls == ci).sum())}) "
                     + " / ".join(f"{x:.3f}" for x in np.mean(r, 0)[:3]) + f" / {100 * np.mean(r, 0)[3]:.1f} %"
                     for ci, (c, r) in enumerate(rows.items()) if r]
            print(f"  {name:26s} " + " | ".join(cells) + f"; fired on {int((fired > 0).sum())}", flush=True)


if __name__ == "__main__":
    main()
