#!/bin/bash
# A third training seed for each decoder of the pilot (run.sh's dec64, run_stride.sh's knots
# 5..25 and 2, 5..25): the recipe of run.sh, seed 2, one run at a time on one torch thread.
set -e
cd "$(dirname "$0")/../../.."
export OMP_NUM_THREADS=1 MKL_NUM_THREADS=1
C=".venv/bin/c2ftp train coarse --preset edge --resume --quiet --data data/metric data/commonroad data/mona --epochs 6 --max-train-samples 20000 --train-set lr_schedule=cosine --train-set aug_mirror_p=0.5 --train-set aug_speed_range=0.15 --train-set aug_truncate_p=0.3"
date; echo dec64 s2; $C --out runs/dec64_s2 --seed 2 > runs/dec64_s2.log 2>&1
date; echo knots5 s2; $C --out runs/knots5_s2 --seed 2 --model-set dec_knots=5,10,15,20,25 > runs/knots5_s2.log 2>&1
date; echo knots6 s2; $C --out runs/knots6_s2 --seed 2 --model-set dec_knots=2,5,10,15,20,25 > runs/knots6_s2.log 2>&1
date
