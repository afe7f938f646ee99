#!/bin/bash
# Issue 38's second decoder pilot: the decoder LSTM at one step a second (dec_stride 5: 5 LSTM steps)
# beside run.sh's dec64 runs (same recipe, same seeds). Scored by score.py and jerk.py.
# First form (runs/stride5_s*, results_stride_perstep.txt, jerk_stride_perstep.txt): each LSTM step's
# Linear gave its 5 future steps directly -> zig-zag means (median jerk ~100 m/s^3 against ~5).
# Second form (runs/spline5_s*): each step gives its knot, the steps between on a natural cubic spline.
set -e
cd "$(dirname "$0")/../../.."
export OMP_NUM_THREADS=1 MKL_NUM_THREADS=1
C=".venv/bin/c2ftp train coarse --preset edge --resume --quiet --data data/metric data/commonroad data/mona --epochs 6 --max-train-samples 20000 --train-set lr_schedule=cosine --train-set aug_mirror_p=0.5 --train-set aug_speed_range=0.15 --train-set aug_truncate_p=0.3"
for s in 0 1; do
  date; echo "dec_stride 5 (spline) seed $s"
  $C --out runs/spline5_s$s --seed $s --model-set dec_stride=5 > runs/spline5_s$s.log 2>&1
done
date
