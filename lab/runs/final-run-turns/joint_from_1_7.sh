#!/bin/bash
# the joint stage straight from 1.7's stage-2 coarse.pt relabelled to the CTRV base + 0.08 dead zone
# (no warm-started coarse stage): does the joint stage alone adapt the module to the new base?
cd /work/main
.venv/bin/c2ftp train --preset edge --resume --quiet joint --data data/metric data/commonroad data/mona --out runs/jctrv --epochs 4 --max-train-samples 0 --train-set lr_schedule=cosine --train-set early_stop_patience=2 --train-set joint_mse_weight=3.0 --train-set joint_noise=latin_hypercube --train-set joint_coarse_weight=0.0 --train-set joint_placement=by_probability --train-set joint_jerk_weight=1.0 --train-set joint_near_weight=0.0 --train-set aug_mirror_p=0.5 --train-set aug_speed_range=0.15 --train-set aug_truncate_p=0.3 --model-set kinematic_base=ctrv --model-set base_yaw_deadzone_rad_s=0.08
mkdir -p /tmp/d_jctrv && cp runs/jctrv/joint.pt /tmp/d_jctrv/
PYTHONPATH=. .venv/bin/python lab/turning/warm_pilots.py 3000 /tmp/d_jctrv
