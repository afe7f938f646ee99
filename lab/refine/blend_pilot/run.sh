#!/bin/bash
# stage 3 trained with the blend ramp in its loss, beside the same recipe without it (issue: a fine
# stage that never makes its samples worse). Both from models/edge (its joint.pt, stage-1
# denoiser.pt), seed 0, the turning final run's stage-3 recipe at 5 epochs of 30,000 samples (the first session stopped both at 2 and ran them side by side; resumed to 5 one at a time: results.txt).
set -e
cd "$(dirname "$0")/../../.."
C=".venv/bin/c2ftp train --preset edge --resume --quiet"
D="--data data/metric data/commonroad data/mona"
AUG="--train-set aug_mirror_p=0.5 --train-set aug_speed_range=0.15 --train-set aug_truncate_p=0.3"
R="--init models/edge --seed 0 --epochs 5 --max-train-samples 30000 --train-set lr_schedule=cosine --train-set early_stop_patience=3 --train-set refine_lr=2e-4 --train-set refine_sample_weight=0.1 --model-set eps_basis=8 --model-set eps_basis_kind=dct $AUG"
mkdir -p runs/p39_plain runs/p39_blend
$C refine $D --out runs/p39_plain $R > runs/p39_plain/log.txt 2>&1 &
$C refine $D --out runs/p39_blend $R --train-set refine_blend=10,25,1.0 > runs/p39_blend/log.txt 2>&1 &
wait
date
