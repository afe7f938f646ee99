"""pilot: lateral decision argmax(p_lat x w) with w = (1, w_left, w_right) chosen on NGSIM val (max of min recall, accuracy >= argmax's), 1.6's coarse module; then NGSIM test"""
import numpy as np, torch
from c2ftp.data.samples import SampleSet
from c2ftp.evaluation.cli import model_inputs
from c2ftp.training.checkpoint import load_run
coarse, _, _ = load_run("models/edge")
def probs(path):
    s = SampleSet.load(path)
    h, nb, m = (torch.from_numpy(x) for x in model_inputs(s))
    P = []
    with torch.no_grad():
        for a in range(0, len(s), 1000):
            g, pl, plo = coarse(h[a:a+1000], nb[a:a+1000], m[a:a+1000]); P.append(pl.numpy())
    return np.concatenate(P), s.lat
def stats(P, lat, w):
    pred = (P * w).argmax(1)
    return (pred == lat).mean(), [((pred == c) & (lat == c)).sum() / max((lat == c).sum(), 1) for c in range(3)]
Pv, lv = probs("data/metric/val.npz")
a0, _ = stats(Pv, lv, np.ones(3))
grid = np.round(np.arange(1, 8.01, 0.25), 2)
cands = []
for wl in grid:
    for wr in grid:
        acc, rec = stats(Pv, lv, np.array([1, wl, wr]))
        if acc >= a0: cands.append((min(rec[1], rec[2]), acc, wl, wr, rec))
cands.sort(key=lambda c: (-c[0], -c[1]))
print("val argmax acc", a0, "chosen", cands[0])
Pt, lt = probs("data/metric/test.npz")
for w in [(1, 1, 1), (1, cands[0][2], cands[0][3])]:
    print("test", w, stats(Pt, lt, np.array(w)))
