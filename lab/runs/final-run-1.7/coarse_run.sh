#!/bin/bash
# issue 22: is CommonRoad's loss in the ramp coarse stage a matter of its share? 1.7's coarse recipe with CommonRoad's train samples 4x
set -e
cd /work/main
export OMP_NUM_THREADS=1 MKL_NUM_THREADS=1
B=.venv/bin
AUG="--train-set aug_mirror_p=0.5 --train-set aug_speed_range=0.15 --train-set aug_truncate_p=0.3"
date; echo coarse
$B/c2ftp train --preset edge --resume --quiet coarse --data data/metric data/commonroad data/mona --repeat data/commonroad=4 --out runs/r19 --epochs 12 --max-train-samples 0 --train-set lr_schedule=cosine --train-set early_stop_patience=3 --train-set coarse_mse_weight=0.05 $AUG --model-set residual_ramp=true
date; echo val
mkdir -p runs/r19/coarse_only && ln -sf ../coarse.pt runs/r19/coarse_only/coarse.pt
$B/python -m lab.recipe.study --runs runs/r19/coarse_only --denoiser-from models/edge --json runs/r19/val_study.json > runs/r19/val_study.txt 2>&1
date; echo done
