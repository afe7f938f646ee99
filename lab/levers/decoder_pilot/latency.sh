#!/bin/bash
# What the knotted decoder buys a whole prediction: the pilot's knots 5, 10, .., 25 coarse stage
# (runs/knots5_s2, seed 2) and the shipped coarse stage (models/edge joint.pt), each exported with
# the shipped refine.pt the same way (uncalibrated, tau 10), timed side by side through the
# runtime (benchmarks/bundle_latency.py, blocks of 10 calls, NGSIM test targets).
# Latency only: the pilot's coarse stage is not the shipped one's equal (6 epochs of 20,000).
set -e
cd "$(dirname "$0")/../../.."
export OMP_NUM_THREADS=1 MKL_NUM_THREADS=1
T=${TMPDIR:-/tmp}/c2ftp-knots-latency
rm -rf $T && mkdir -p $T/knots5 $T/shipped
ln -s "$(pwd)/runs/knots5_s2/coarse.pt" $T/knots5/coarse.pt
ln -s "$(pwd)/models/edge/refine.pt" $T/knots5/refine.pt
ln -s "$(pwd)/models/edge/joint.pt" $T/shipped/joint.pt
ln -s "$(pwd)/models/edge/refine.pt" $T/shipped/refine.pt
for b in knots5 shipped; do
  .venv/bin/c2ftp export --checkpoint $T/$b --out $T/$b-bundle --placement by_probability --noise latin_hypercube \
    --roads "highway and urban" > $T/$b-export.txt 2>&1
done
.venv/bin/python benchmarks/bundle_latency.py --bundle shipped=$T/shipped-bundle@10 --bundle knots5=$T/knots5-bundle@10 \
  --targets 1,32,64 --threads 1,2 --calls 10 --rounds 6 --inputs data/metric/test.npz \
  --json lab/levers/decoder_pilot/latency_knots5.json
