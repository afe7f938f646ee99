"""paired comparison on validation (1.6's subsets): per-sample minADE/minFDE@5s, mean over sampling seeds,
of run B against run A, paired bootstrap 95 % interval of mean(B)/mean(A) - 1.
python runs/r20/paired.py A B SEEDS JSON"""
import json, sys
import numpy as np
from lab.common import DOMAINS
from c2ftp.data.samples import SampleSet
from c2ftp.evaluation.cli import predict_checkpoint
from c2ftp.metrics.trajectory import jerk
A, B, seeds, out = sys.argv[1], sys.argv[2], [int(x) for x in sys.argv[3].split(",")], sys.argv[4]

def per_sample(run, s):
    ade, fde, mr, jk = [], [], [], []
    for seed in seeds:
        o = predict_checkpoint(run, s, 10, 20, seed=seed, show=False)
        d = np.linalg.norm(o["refined"] - s.fut[:, None], axis=-1)  # [B, K, T]
        a = d.mean(-1).min(-1); f = d[..., -1].min(-1)
        ade.append(a); fde.append(f); mr.append(f > 2.0); jk.append(jerk(o["refined"]).reshape(len(s), -1).mean(-1))
    return {k: np.mean(v, 0) for k, v in dict(ade=ade, fde=fde, mr=mr, jerk=jk).items()}

res = {}
rng = np.random.default_rng(0)
for name, path in DOMAINS.items():
    s = SampleSet.load(path)
    keep = np.sort(np.random.default_rng(0).choice(len(s), 3000, replace=False)) if 3000 < len(s) else np.arange(len(s))
    s = s.subset(keep)
    a, b = per_sample(A, s), per_sample(B, s)
    idx = rng.integers(0, len(s), (10000, len(s)))
    res[name] = {"n": len(s)}
    for m in ("ade", "fde", "mr", "jerk"):
        ratio = b[m][idx].mean(1) / np.maximum(a[m][idx].mean(1), 1e-12) - 1
        res[name][m] = {"A": float(a[m].mean()), "B": float(b[m].mean()), "change": float(b[m].mean() / max(a[m].mean(), 1e-12) - 1),
                        "ci95": [float(np.quantile(ratio, 0.025)), float(np.quantile(ratio, 0.975))]}
        r = res[name][m]
        print(f"{name} {m}: A {r['A']:.4f} B {r['B']:.4f} change {100*r['change']:+.1f} % [95 %: {100*r['ci95'][0]:+.1f}, {100*r['ci95'][1]:+.1f}]", flush=True)
json.dump({"A": A, "B": B, "seeds": seeds, "domains": res}, open(out, "w"), indent=1)
