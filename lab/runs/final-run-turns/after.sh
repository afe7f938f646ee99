#!/bin/bash
# after the final run: export both stage-3 seeds with parity, calibrate each on every val split
# (they share joint.pt, so their ratios to the coarse samples compare them directly)
set -e
cd /work/main
B=.venv/bin
VAL="--val ngsim=data/metric/val.npz --val commonroad=data/commonroad/val.npz --val mona=data/mona/val.npz"
for s in "$@"; do
  R=runs/final_s$s; [ "$s" = r17 ] && R=runs/final_r17
  cp runs/final/joint.pt runs/final/coarse.pt runs/final/denoiser.pt runs/final/vlstm.pt $R/
  date; echo export $s
  $B/c2ftp export --check --data data/metric/test.npz --placement by_probability --noise latin_hypercube \
     --checkpoint $R --out $R/bundle-plain --roads "highway and urban" > $R/export_parity.txt 2>&1
  tail -3 $R/export_parity.txt
  date; echo calibrate $s
  $B/c2ftp calibrate --quiet --bundle $R/bundle-plain --steps 5 $VAL --json $R/calibration_val.json --out $R/bundle-cal
done
date; echo done
