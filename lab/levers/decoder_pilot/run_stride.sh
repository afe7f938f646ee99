#!/bin/bash
# Issue 38's second decoder pilot: the decoder LSTM stepping at a few future steps (knots) beside
# run.sh's dec64 runs (same recipe, same seeds). Scored by score.py and jerk.py.
# First form (runs/stride5_s*, results_stride_perstep.txt, jerk_stride_perstep.txt): 5 LSTM steps,
#   each step's Linear giving its 5 future steps directly -> zig-zag means (median jerk ~100 m/s^3
#   against ~5); the code of that form is gone.
# Second form (runs/spline5_s*, results_spline.txt): knots 5, 10, 15, 20, 25 (then dec_stride=5),
#   each step's knot, the steps between on a natural cubic spline.
# Third (runs/knots6_s*, results_knots6.txt): knots 2, 5, 10, 15, 20, 25 (a knot at 0.4 s for the
#   first second, which the second form lost on NGSIM).
set -e
cd "$(dirname "$0")/../../.."
export OMP_NUM_THREADS=1 MKL_NUM_THREADS=1
C=".venv/bin/c2ftp train coarse --preset edge --resume --quiet --data data/metric data/commonroad data/mona --epochs 6 --max-train-samples 20000 --train-set lr_schedule=cosine --train-set aug_mirror_p=0.5 --train-set aug_speed_range=0.15 --train-set aug_truncate_p=0.3"
KNOTS=${KNOTS:-2,5,10,15,20,25}
NAME=${NAME:-knots6}
for s in 0 1; do
  date; echo "dec_knots $KNOTS seed $s"
  $C --out runs/${NAME}_s$s --seed $s --model-set dec_knots=$KNOTS > runs/${NAME}_s$s.log 2>&1
done
date
