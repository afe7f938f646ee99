#!/bin/bash
# after runs/r20/run.sh (and the format bump): export with parity, whole test splits (3 seeds, beside the peer), step study
set -e
cd /work/main
export OMP_NUM_THREADS=1 MKL_NUM_THREADS=1
B=.venv/bin
date; echo export
$B/c2ftp export --check --data data/metric/test.npz --placement by_probability --noise latin_hypercube --checkpoint runs/r20 --out runs/r20-bundle --roads "highway and urban"
WTA=models/edge/wta/seed0/wta.pt,models/edge/wta/seed1/wta.pt,models/edge/wta/seed2/wta.pt
for d in metric:ngsim_metric:metric commonroad:commonroad:metric mona:mona:mona; do
  IFS=: read dir name gv <<< "$d"
  date; echo eval $name
  $B/c2ftp evaluate --seeds 0,1,2 --threads 1 --wta $WTA --bundle runs/r20-bundle --data data/$dir/test.npz --grid-val data/$gv/val.npz \
    --vlstm models/edge/vlstm.pt --json runs/r20/eval_$name.json --plot runs/r20/cases_$name.png > runs/r20/eval_$name.txt 2>/dev/null
done
date; echo step study
$B/python benchmarks/step_study.py --bundle runs/r20-bundle --data data/metric/test.npz data/commonroad/test.npz data/mona/test.npz \
  --taus 0,1,2,3,5,10,15 --seeds 0 --json runs/r20/step_study.json --plot runs/r20/step_study.png --markdown runs/r20/step_study.md > /dev/null
date; echo done
