"""Choosing the kinematic samples' rule (c2ftp_runtime.turns) on validation splits.

The training roads hardly turn, so the rule is chosen on each validation split twice over: as
recorded, and bent (every sample laid onto a bent road, c2ftp.data.augment.bend: real
dynamics on curved geometry). The rule:

1. Candidates: every (min_yaw_rate_rad_s, share) of ``MIN_YAW_RATES`` x ``SHARES``.
2. Each is scored by its minFDE at 1 s and 5 s over the model's samples alone (ratio), per
   set and motion class (c2ftp.metrics.motion).
3. A candidate is *safe* when on every recorded split the straight-moving targets' ratios at
   1 s and 5 s stay within ``STRAIGHT_TOL``: the straight road does not pay for the turns.
4. The safe candidate with the lowest mean ratio over the bent splits' turning targets at 5 s
   is chosen; none safe (or none better than 1): no mixing.
"""
from __future__ import annotations

import itertools

import numpy as np
import torch

from c2ftp.data.augment import Augment
from c2ftp.data.batches import Batch
from c2ftp.data.samples import SampleSet
from c2ftp.metrics.motion import CLASSES, motion_classes
from c2ftp.metrics.trajectory import min_ade_fde
from c2ftp_runtime.turns import TurnMix, mix_in

MIN_YAW_RATES = (0.05, 0.08, 0.12, 0.2)  # rad/s
SHARES = (0.1, 0.2, 0.3)
STRAIGHT_TOL = 1.005
BEND_SEED = 7


def bent_copy(s: SampleSet, seed: int = BEND_SEED) -> SampleSet:
    """Every sample of ``s`` bent (Augment(bend_p=1): its angle, start and radius drawn from
    ``seed``); labels and bookkeeping fields kept."""
    arrs = [np.ascontiguousarray(a, dt) for a, dt in ((s.hist, np.float32), (s.fut, np.float32), (s.nbrs, np.float32),
                                                     (s.nbrs_mask, bool), (s.lat, np.int64), (s.lon, np.int64))]
    out = Augment(bend_p=1.0)(Batch(*(torch.from_numpy(a) for a in arrs)), np.random.default_rng(seed))
    b = s.subset(np.arange(len(s)))
    b.hist, b.fut, b.nbrs, b.nbrs_mask = out.hist.numpy(), out.fut.numpy(), out.nbrs.numpy(), out.nbrs_mask.numpy()
    return b


def class_fde(traj, s: SampleSet, classes) -> dict:
    """{class: (minFDE@1s, minFDE@5s, n)} over the classes present."""
    out = {}
    for i, c in enumerate(CLASSES):
        sel = classes == i
        if sel.any():
            _, fde = min_ade_fde(traj[sel], s.fut[sel])
            out[c] = (fde[0], fde[-1], int(sel.sum()))
    return out


def study(sets: dict, dt_s: float) -> dict:
    """``sets`` {name: (SampleSet, trajectories [N, K, T, 2], bent: bool)} -> the report: every
    candidate's ratios per set and class, and the choice (rules 1-4)."""
    cls = {n: motion_classes(s.hist, s.fut, dt_s) for n, (s, _, _) in sets.items()}
    base = {n: class_fde(t, s, cls[n]) for n, (s, t, _) in sets.items()}
    rows = []
    for my, sh in itertools.product(MIN_YAW_RATES, SHARES):
        mix = TurnMix(my, sh)
        r = {}
        for n, (s, t, _) in sets.items():
            mixed, counts = mix_in(t, s.hist, mix, dt_s)
            got = class_fde(mixed, s, cls[n])
            r[n] = {c: {"fde1": got[c][0] / base[n][c][0], "fde5": got[c][1] / base[n][c][1]} for c in got}
            r[n]["mixed_share"] = float((counts > 0).mean())
        rows.append({"min_yaw_rate_rad_s": my, "share": sh, "ratios": r})
    best, best_val = None, 1.0
    for row in rows:
        r = row["ratios"]
        safe = all(max(r[n]["straight"]["fde1"], r[n]["straight"]["fde5"]) <= STRAIGHT_TOL
                   for n, (_, _, bent) in sets.items() if not bent and "straight" in r[n])
        turns = [r[n]["turning"]["fde5"] for n, (_, _, bent) in sets.items() if bent and "turning" in r[n]]
        if safe and turns and float(np.mean(turns)) < best_val:
            best, best_val = row, float(np.mean(turns))
    chosen = None if best is None else TurnMix(best["min_yaw_rate_rad_s"], best["share"]).to_json()
    return {"candidates": rows, "chosen": chosen, "straight_tol": STRAIGHT_TOL,
            "counts": {n: {c: v[2] for c, v in base[n].items()} for n in base},
            "base_fde5": {n: {c: v[1] for c, v in base[n].items()} for n in base}}
