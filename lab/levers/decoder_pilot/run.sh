#!/bin/bash
# Issue 38's model-side lever, piloted: the coarse decoder's LSTM at dec_dim 32 beside the shipped 64,
# the coarse stage alone from scratch at the turning pilots' scale (6 epochs of 20,000 samples, CV base,
# the recipe's augmentation), training seeds 0 and 1, one run at a time on one torch thread (the other
# core stays free). Scored by score.py. Runs land in runs/dec{64,32}_s{0,1} (not kept).
set -e
cd "$(dirname "$0")/../../.."
export OMP_NUM_THREADS=1 MKL_NUM_THREADS=1
C=".venv/bin/c2ftp train coarse --preset edge --resume --quiet --data data/metric data/commonroad data/mona --epochs 6 --max-train-samples 20000 --train-set lr_schedule=cosine --train-set aug_mirror_p=0.5 --train-set aug_speed_range=0.15 --train-set aug_truncate_p=0.3"
for s in 0 1; do
  for d in 64 32; do
    date; echo "dec_dim $d seed $s"
    $C --out runs/dec${d}_s$s --seed $s --model-set dec_dim=$d > runs/dec${d}_s$s.log 2>&1
  done
done
date
