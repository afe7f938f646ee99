"""Val subsets: the hypotheses pilot's K hypotheses, refined by 1.6's denoiser (tau 10), and the union of the top-10 hypotheses with 10 of 1.6's samples.

    python -m lab.hypotheses.refined_by_1_6.py runs/hyp_a   (writes runs/hyp_a/union.json)
"""
import sys, json
import numpy as np, torch
from lab.hypotheses.study import load_pilot, score
from lab.common import val_subsets
from c2ftp.training.checkpoint import load_run
from c2ftp.evaluation.cli import predict_checkpoint, model_inputs

run = sys.argv[1]
model = load_pilot(run)
_, den, _ = load_run("models/edge")
res = {}
for name, s in val_subsets(3000).items():
    h, nb, m = (torch.from_numpy(x) for x in model_inputs(s))
    with torch.no_grad():
        hyps, logits = [], []
        for a in range(0, len(s), 500):
            t, l, _, _ = model(h[a:a+500], nb[a:a+500], m[a:a+500]); hyps.append(t); logits.append(l)
        hyp = torch.cat(hyps); lg = torch.cat(logits)
        ref = torch.cat([den.refine(hyp[a:a+500], den.context(h[a:a+500], nb[a:a+500], m[a:a+500]), 10) for a in range(0, len(s), 500)])
    o = predict_checkpoint("models/edge", s, 10, 20, seed=0, show=False)
    order = lg.argsort(-1, descending=True).numpy()
    top10 = np.take_along_axis(hyp.numpy(), order[:, :10, None, None], 1)
    r = {"hyp": score(hyp.numpy(), s), "hyp_refined_by_1.6": score(ref.numpy(), s),
         "1.6": score(o["refined"], s), "1.6_coarse": score(o["samples"], s),
         "union_top10hyp_10of1.6": score(np.concatenate([top10, o["refined"][:, :10]], 1), s)}
    res[name] = r
    for k, v in r.items():
        print(name, k, {a: round(b, 3) for a, b in v.items()}, flush=True)
json.dump(res, open(f"{run}/union.json", "w"), indent=1)
