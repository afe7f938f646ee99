"""The stride pilot's smoothness check: the coarse mode means' jerk (third differences of
position over dt^3, m/s^3) per future step, dec64 vs a knotted decoder (knots after steps 5,
10, 15, 20), NGSIM / MONA val subsets (3,000 each, lab.common.val_subsets).

    python -m lab.levers.decoder_pilot.jerk runs/dec64_s0 runs/stride5_s0 ...
"""
from __future__ import annotations

import sys
import tempfile
from pathlib import Path

import numpy as np

from c2ftp.evaluation.cli import predict_checkpoint
from lab.common import run_with_denoiser, val_subsets

DT = 0.2


def main(runs):
    sets = val_subsets(3000)
    with tempfile.TemporaryDirectory() as tmp:
        for run in runs:
            d = run_with_denoiser(Path(run), Path("models/edge"), Path(tmp))
            for name in ("ngsim", "mona"):
                s = sets[name]
                out = predict_checkpoint(d, s, steps=1, k=20, seed=0, show=False, placement="by_probability",
                                         noise="latin_hypercube")
                g = out["gauss"][..., :2]  # [B, 6, 25, 2]
                p = np.concatenate([np.broadcast_to(s.hist[:, None, -3:], g.shape[:2] + (3, 2)), g], axis=2)
                j = np.linalg.norm(np.diff(p, n=3, axis=2), axis=-1) / DT ** 3  # [B, 6, 25]: jerk at step 1..25
                med = np.median(j.reshape(-1, j.shape[-1]), axis=0)
                print(f"{run} {name}: median |jerk| of the mode means by step (m/s^3): "
                      + " ".join(f"{v:.2f}" for v in med), flush=True)
                print(f"{'':{len(run)}} {name}: mean over steps {med.mean():.3f}, at steps 6/11/16/21 "
                      f"{med[[5, 10, 15, 20]].mean():.3f}, elsewhere (3..25) {np.delete(med, [0, 1, 5, 10, 15, 20]).mean():.3f}")


if __name__ == "__main__":
    main(sys.argv[1:])
