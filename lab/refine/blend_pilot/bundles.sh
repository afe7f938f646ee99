#!/bin/bash
# the pilot's two stage-3 runs as bundles with 1.7's settings (models/edge/calibration.json), for score.py
set -e
cd "$(dirname "$0")/../../.."
for v in plain blend; do
  d=/tmp/p39_$v; rm -rf $d $d-raw $d-bundle; mkdir -p $d
  cp models/edge/joint.pt models/edge/denoiser.pt $d/ && cp runs/p39_$v/refine.pt $d/
  .venv/bin/c2ftp export --checkpoint $d --out $d-raw --check --data data/metric/test.npz --placement by_probability \
    --noise latin_hypercube --roads "highway and urban" | tail -n 1
  .venv/bin/c2ftp calibrate --bundle $d-raw --settings-from models/edge/calibration.json --out $d-bundle --quiet | tail -n 1
done
