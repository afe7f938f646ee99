"""Stage 3 on K learned hypotheses: 1.6's refine denoiser fine-tuned through the unrolled loop
starting from the hypotheses pilot's (frozen) K trajectories; val each epoch at tau 3/10.

    python -m lab.hypotheses.stage3_on_hypotheses.py runs/hyp_a runs/hyp_ar 4 2e-4
(from the repository root: the pilot run dir, an output dir, epochs, lr; writes OUT/log.json, OUT/den.pt)
"""
import sys, json, math, time
import numpy as np, torch
from lab.hypotheses.study import load_pilot, score
from lab.common import val_subsets
from c2ftp.training.checkpoint import load_run
from c2ftp.training.objectives import jerk
from c2ftp.data.batches import Batch, load_split
from c2ftp.data.augment import Augment
from c2ftp.evaluation.cli import model_inputs
from c2ftp.metrics.trajectory import jerk as np_jerk

run, out = sys.argv[1], sys.argv[2]
epochs, per_epoch, lr = int(sys.argv[3]), 30000, float(sys.argv[4])
jw = float(sys.argv[5]) if len(sys.argv) > 5 else 1.0
torch.manual_seed(0)
hyp = load_pilot(run)
for p in hyp.parameters(): p.requires_grad_(False)
_, den, _ = load_run("models/edge")
den.train()
opt = torch.optim.Adam([p for p in den.parameters() if p.requires_grad], lr=lr)
train = load_split(["data/metric", "data/mona"] + ["data/commonroad"] * 4, "train")
tb = Batch.from_samples(train)
aug = Augment(0.5, 0.15, 0.3)
sets = val_subsets(3000)
rng = np.random.default_rng(0)
taus = (3, 10, 15)

def evaluate(tag):
    den.eval(); res = {}
    for name, s in sets.items():
        h, nb, m = (torch.from_numpy(x) for x in model_inputs(s))
        for tau in (3, 10):
            with torch.no_grad():
                ref = torch.cat([den.refine(hyp(h[a:a+500], nb[a:a+500], m[a:a+500])[0], den.context(h[a:a+500], nb[a:a+500], m[a:a+500]), tau) for a in range(0, len(s), 500)]).numpy()
            r = score(ref, s); r["jerk"] = float(np_jerk(ref).mean()); res[f"{name}@{tau}"] = r
            print(tag, name, tau, {k: round(v, 4) for k, v in r.items()}, flush=True)
    den.train(); return res

log = {"epochs": []}
log["start"] = evaluate("start")
steps = per_epoch // 128
for ep in range(1, epochs + 1):
    t0 = time.time(); tot = 0.0
    for i in range(steps):
        g = lr * 0.5 * (1 + math.cos(math.pi * ((ep - 1) * steps + i) / (epochs * steps)))
        for pg in opt.param_groups: pg["lr"] = g
        bt = aug(tb.index(torch.from_numpy(rng.integers(0, len(train), 128))), rng)
        h, f, nb, m, lat, lon = bt.tensors()
        with torch.no_grad(): smp = hyp(h, nb, m)[0]
        pred = den.refine(smp, den.context(h, nb, m), taus[i % 3])
        err = (pred - f[:, None]).norm(dim=-1)
        ade, fde = err.mean(-1), err[..., -1]
        loss = ade.min(1).values.mean() + fde.min(1).values.mean() + 0.1 * ade.mean() + jw * jerk(pred).mean()
        opt.zero_grad(); loss.backward(); torch.nn.utils.clip_grad_norm_(den.parameters(), 10.0); opt.step()
        tot += float(loss.detach())
        if i % 50 == 0: print(f"epoch {ep} step {i}/{steps} loss {tot/(i+1):.3f} {time.time()-t0:.0f}s", flush=True)
    log["epochs"].append({"epoch": ep, "loss": tot / steps, "val": evaluate(f"epoch{ep}")})
    torch.save(den.state_dict(), f"{out}/den.pt")
    json.dump(log, open(f"{out}/log.json", "w"), indent=1)
