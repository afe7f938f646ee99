"""Mean jerk (m per step^3) of the pilots' hypotheses (runs/hyp_a, runs/hyp_b best.pt), the peer (seed 0) and the truth on the validation subsets."""
import sys, torch, numpy as np
sys.path.insert(0, "benchmarks")
from hypotheses_pilot import HypothesisHead, val_sets, predict, predict
from c2ftp.training import checkpoint
from c2ftp.metrics.trajectory import jerk
for run in ["runs/hyp_a", "runs/hyp_b"]:
    ck = torch.load(f"{run}/best.pt", weights_only=False)
    coarse, _ = checkpoint.build_model(checkpoint.load(ck["args"]["init"]))
    m = HypothesisHead(coarse, 20, 512, 2); m.load_state_dict(ck["state_dict"])
    print(run, "epoch", ck["epoch"], {n: round(float(jerk(predict(m, s)).mean()), 4) for n, s in val_sets(3000).items()})
peer, _ = checkpoint.build_model(checkpoint.load("models/wta/seed0/wta.pt"))
print("peer seed0", {n: round(float(jerk(predict(peer, s)).mean()), 4) for n, s in val_sets(3000).items()})
print("truth", {n: round(float(jerk(s.fut).mean()), 4) for n, s in val_sets(3000).items()})
