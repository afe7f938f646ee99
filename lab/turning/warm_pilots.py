"""Warm-start pilots for the final run: the shipped coarse module (models/edge/coarse.pt) fine-tuned
for 2 epochs of 40,000 samples (lr 3e-4, cosine, the recipe's augmentation) under four changes, scored by
their coarse samples (sampling seed 0) on 3,000 val samples per domain by motion class, on the
NGSIM / MONA subsets bent (turn_mix.bent_copy) and on the synthetic turns. Output: warm_pilots.txt.

    mkdir -p /tmp/ship && cp models/edge/coarse.pt /tmp/ship/  # "ship": the coarse stage alone, not joint.pt
    python -m lab.turning.warm_pilots 3000 /tmp/ship runs/p_cv runs/p_ctrv runs/p_ctrv_vb runs/p_cv_vb

The runs (not kept), from the repository root:

    C=".venv/bin/c2ftp train coarse --preset edge --quiet --data data/metric data/commonroad data/mona --init models/edge --epochs 2 --max-train-samples 40000 --train-set lr_schedule=cosine --train-set early_stop_patience=3 --train-set coarse_mse_weight=0.05 --train-set coarse_mse_epochs=0 --train-set coarse_lr=3e-4 --train-set aug_mirror_p=0.5 --train-set aug_speed_range=0.15 --train-set aug_truncate_p=0.3"
    VB="--train-set aug_bend_p=0.15 --train-set aug_bend_ahead_s=-1 --train-set aug_bend_min_yaw_rate_rad_s=0.1"
    CTRV="--model-set kinematic_base=ctrv --model-set base_yaw_deadzone_rad_s=0.08"
    $C --out runs/p_cv
    $C --out runs/p_ctrv $CTRV
    $C --out runs/p_ctrv_vb $CTRV $VB
    $C --out runs/p_cv_vb $VB
"""
import sys
import tempfile
from pathlib import Path

from c2ftp.data.turning import turning_set
from c2ftp.evaluation.cli import predict_checkpoint
from c2ftp.evaluation.turn_mix import bent_copy
from lab.common import val_subsets, run_with_denoiser
from lab.turning.study import score

n = int(sys.argv[1])
runs = sys.argv[2:]
sets = val_subsets(n)
sets["ngsim bent"] = bent_copy(sets["ngsim"])
sets["mona bent"] = bent_copy(sets["mona"])
sets["synthetic"] = turning_set()[0]
with tempfile.TemporaryDirectory() as tmp:
    for run in runs:
        d = run_with_denoiser(Path(run), Path("models/edge"), Path(tmp))
        line = []
        for name, s in sets.items():
            out = predict_checkpoint(d, s, steps=1, k=20, seed=0, show=False, placement="by_probability", noise="latin_hypercube")
            r = score(out["samples"], s)
            line.append(f"{name}: " + " ".join(f"{c} {v['minFDE'][-1]:.3f}/{v['minFDE'][4]:.3f}" for c, v in r.items() if c in ("straight", "turning", "all")))
        print(run, " | ".join(line), flush=True)
