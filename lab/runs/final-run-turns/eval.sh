#!/bin/bash
# evaluate the chosen seed's calibrated bundle on the three test splits (the Makefile's evaluate)
set -e
cd /work/main
R=$1
B=.venv/bin
WTA=models/edge/wta/seed0/wta.pt,models/edge/wta/seed1/wta.pt,models/edge/wta/seed2/wta.pt
EVAL="$B/c2ftp evaluate --seeds 0,1,2 --threads 1 --wta $WTA --bundle $R/bundle-cal --vlstm models/edge/vlstm.pt"
date; $EVAL --data data/metric/test.npz --grid-val data/metric/val.npz --json $R/eval_ngsim_metric.json --plot $R/cases_ngsim_metric.png
date; $EVAL --data data/commonroad/test.npz --grid-val data/metric/val.npz --json $R/eval_commonroad.json --plot $R/cases_commonroad.png
date; $EVAL --data data/mona/test.npz --grid-val data/mona/val.npz --json $R/eval_mona.json --plot $R/cases_mona.png
date; echo done
