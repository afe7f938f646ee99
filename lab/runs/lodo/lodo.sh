#!/bin/bash
# leave-one-domain-out at pilot scale (every stage, augmented, the final recipe's settings, short schedules)
cd /work/main
export OMP_NUM_THREADS=1
AUG="--train-set aug_mirror_p=0.5 --train-set aug_speed_range=0.15 --train-set aug_truncate_p=0.3"
T=".venv/bin/c2ftp train --preset edge --resume --quiet"
run() { out=$1; shift; data="$@"
  $T denoiser --data $data --out $out --epochs 20 --train-set lr_schedule=cosine $AUG
  $T coarse --data $data --out $out --epochs 5 --max-train-samples 20000 --train-set lr_schedule=cosine --train-set coarse_mse_weight=0.05 $AUG
  $T joint --data $data --out $out --epochs 3 --max-train-samples 10000 --train-set lr_schedule=cosine --train-set joint_mse_weight=3.0 \
     --train-set joint_noise=latin_hypercube --train-set joint_placement=by_probability $AUG
  $T refine --data $data --out $out --epochs 3 --max-train-samples 10000 --train-set lr_schedule=cosine --train-set refine_lr=2e-4 \
     --train-set refine_sample_weight=0.1 --model-set eps_basis=8 --model-set eps_basis_kind=dct $AUG
}
run runs/lodo_no_mona data/metric data/commonroad > runs/lodo_no_mona.log 2>&1
run runs/lodo_no_us101 data/mona > runs/lodo_no_us101.log 2>&1
echo lodo-done
