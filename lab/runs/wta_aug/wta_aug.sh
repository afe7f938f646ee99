#!/bin/bash
# fairness check (issue 22): the WTA peer trained with the C2F-TP stages' augmentation, seed 0
cd "$(dirname "$0")/../.."
export OMP_NUM_THREADS=1
AUG="--train-set aug_mirror_p=0.5 --train-set aug_speed_range=0.15 --train-set aug_truncate_p=0.3"
.venv/bin/c2ftp train wta --preset edge --resume --quiet --data data/metric data/commonroad data/mona --out lab/runs/wta_aug/seed0 --seed 0 $AUG
for d in metric:ngsim_metric commonroad:commonroad mona:mona; do
  dir=${d%%:*}; name=${d##*:}; gv=data/metric/val.npz; [ $dir = mona ] && gv=data/mona/val.npz
  .venv/bin/c2ftp evaluate --seeds 0 --threads 1 --wta models/edge/wta/seed0/wta.pt,lab/runs/wta_aug/seed0/wta.pt \
    --bundle runtime/c2ftp_runtime/bundles/c2ftp-edge --data data/$dir/test.npz --grid-val $gv --json lab/runs/wta_aug/eval_$name.json
done
