"""Mean jerk (m per step^3) of the pilots' hypotheses (runs/hyp_a, runs/hyp_b best.pt), the peer (seed 0) and the truth on the validation subsets."""
import sys
from lab.hypotheses.study import load_pilot, predict
from lab.common import val_subsets
from c2ftp.training import checkpoint
from c2ftp.metrics.trajectory import jerk
sets = val_subsets(3000)
for run in ["runs/hyp_a", "runs/hyp_b"]:
    m = load_pilot(run)
    print(run, {n: round(float(jerk(predict(m, s)).mean()), 4) for n, s in sets.items()})
peer, _ = checkpoint.build_model(checkpoint.load("models/edge/wta/seed0/wta.pt"))
print("peer seed0", {n: round(float(jerk(predict(peer, s)).mean()), 4) for n, s in sets.items()})
print("truth", {n: round(float(jerk(s.fut).mean()), 4) for n, s in sets.items()})
