#!/bin/bash
# the turning final run (not shipped; docs/HISTORY.md "The turning final run"): the coarse
# module warm-started from 1.7's coarse.pt on a CTRV base with
# a 0.08 rad/s yaw dead zone (3 full passes), the joint stage, stage 3 at two seeds.
set -e
cd /work/main
C=".venv/bin/c2ftp train --preset edge --resume --quiet"
D="--data data/metric data/commonroad data/mona"
AUG="--train-set aug_mirror_p=0.5 --train-set aug_speed_range=0.15 --train-set aug_truncate_p=0.3"
M="--model-set kinematic_base=ctrv --model-set base_yaw_deadzone_rad_s=0.08"
date; echo coarse
$C coarse $D --out runs/final --init models/edge --epochs 3 --max-train-samples 0 --train-set lr_schedule=cosine --train-set early_stop_patience=3 --train-set coarse_mse_weight=0.05 --train-set coarse_mse_epochs=0 --train-set coarse_lr=3e-4 $AUG $M
date; echo joint
$C joint $D --out runs/final --epochs 4 --max-train-samples 0 --train-set lr_schedule=cosine --train-set early_stop_patience=2 --train-set joint_mse_weight=3.0 --train-set joint_noise=latin_hypercube --train-set joint_coarse_weight=0.0 --train-set joint_placement=by_probability --train-set joint_jerk_weight=1.0 --train-set joint_near_weight=0.0 $AUG $M
for s in 0 1; do
date; echo refine seed $s
mkdir -p runs/final_s$s
$C refine $D --out runs/final_s$s --init runs/final --seed $s --epochs 7 --max-train-samples 30000 --train-set lr_schedule=cosine --train-set early_stop_patience=3 --train-set refine_lr=2e-4 --train-set refine_sample_weight=0.1 --model-set eps_basis=8 --model-set eps_basis_kind=dct $AUG $M
done
date; echo done
