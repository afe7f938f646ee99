#!/bin/bash
# leave-one-domain-out at FULL scale, urban -> highway (issue 22's LODO target): the shipped 1.6
# recipe (Makefile train-edge: denoiser, coarse, joint, refine; no vlstm) trained on MONA alone,
# evaluated on the whole NGSIM and CommonRoad test splits (torch, the runtime's sample chain,
# tau 10, K 20, seeds 0-2), the grid's values chosen on MONA's val split
# usage: lab/runs/lodo/lodo_full.sh [RUN_DIR] [SEED]
set -e
cd "$(dirname "$0")/../.."
export OMP_NUM_THREADS=1 MKL_NUM_THREADS=1
O=${1:-runs/lodo_full}  # run directory
SEED=${2:-0}  # training seed (the JSONs: 0 -> full_no_us101_*, 1 -> full_no_us101_seed1_*)
AUG="--train-set aug_mirror_p=0.5 --train-set aug_speed_range=0.15 --train-set aug_truncate_p=0.3"
T=".venv/bin/c2ftp train --preset edge --resume --quiet --seed $SEED"
S="--train-set lr_schedule=cosine"
date; echo denoiser
$T denoiser --data data/mona --out $O $S --train-set early_stop_patience=10 $AUG
date; echo coarse
$T coarse --data data/mona --out $O --epochs 12 --max-train-samples 0 $S --train-set early_stop_patience=3 --train-set coarse_mse_weight=0.05 $AUG
date; echo joint
$T joint --data data/mona --out $O --epochs 4 --max-train-samples 0 $S --train-set early_stop_patience=2 --train-set joint_mse_weight=3.0 \
  --train-set joint_noise=latin_hypercube --train-set joint_coarse_weight=0.0 --train-set joint_placement=by_probability \
  --train-set joint_jerk_weight=1.0 --train-set joint_near_weight=0.0 $AUG
date; echo refine
$T refine --data data/mona --out $O --epochs 12 --max-train-samples 30000 $S --train-set early_stop_patience=3 --train-set refine_lr=2e-4 \
  --train-set refine_sample_weight=0.1 --model-set eps_basis=8 --model-set eps_basis_kind=dct $AUG
date; echo evaluate
for d in metric:ngsim_metric commonroad:commonroad; do
  .venv/bin/c2ftp evaluate --checkpoint $O --data data/${d%%:*}/test.npz --seeds 0,1,2 --grid-val data/mona/val.npz --json $O/eval_${d##*:}.json
done
date; echo done
