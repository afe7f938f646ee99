#!/bin/bash
# the final run (issue 22 item 3): r19's coarse stage (residual_ramp, CommonRoad 4x), 1.6's stage-1 denoiser,
# then the Makefile's joint and refine commands with
#   COARSE_MODEL="--model-set residual_ramp=true" JOINT_NEAR_W=1.0 REPEAT="--repeat data/commonroad=4"
#   REFINE_EXTRA="--train-set refine_lr=1e-4 --train-set refine_near_weight=3.0 --train-set refine_jerk_weight=10.0"
set -e
cd /work/main
export OMP_NUM_THREADS=1 MKL_NUM_THREADS=1
date; echo joint
.venv/bin/c2ftp train --preset edge --resume --quiet joint --data data/metric data/commonroad data/mona --repeat data/commonroad=4 --out runs/r20 --epochs 4 --max-train-samples 0 --train-set lr_schedule=cosine --train-set early_stop_patience=2 --train-set joint_mse_weight=3.0 --train-set joint_noise=latin_hypercube --train-set joint_coarse_weight=0.0 --train-set joint_placement=by_probability --train-set joint_jerk_weight=1.0 --train-set joint_near_weight=1.0 --train-set aug_mirror_p=0.5 --train-set aug_speed_range=0.15 --train-set aug_truncate_p=0.3
date; echo refine
.venv/bin/c2ftp train --preset edge --resume --quiet refine --data data/metric data/commonroad data/mona --repeat data/commonroad=4 --out runs/r20 --epochs 12 --max-train-samples 30000 --train-set lr_schedule=cosine --train-set early_stop_patience=3 --train-set refine_lr=2e-4 --train-set refine_sample_weight=0.1 --model-set eps_basis=8 --model-set eps_basis_kind=dct --train-set aug_mirror_p=0.5 --train-set aug_speed_range=0.15 --train-set aug_truncate_p=0.3 --train-set refine_lr=1e-4 --train-set refine_near_weight=3.0 --train-set refine_jerk_weight=10.0
date; echo val pilots
.venv/bin/python -m lab.recipe.study --runs runs/r20 --json runs/r20/val_study.json > runs/r20/val_study.txt 2>&1
date; echo done
