"""Does a deeper lateral head on 1.6's frozen interaction context reach the lane-change target
(recall of left and of right >= 60 % on NGSIM test, accuracy no lower than today's 94.6 %,
calibration error <= 0.05)?

1.6's coarse module (models/edge/joint.pt) frozen; its context C [N, 16, 64] flattened is
computed once for every training sample (NGSIM + CommonRoad + MONA, no augmentation; with
--mirror also for each sample's mirror image, lanes and labels left <-> right). Heads trained
on it with plain cross-entropy, 5 epochs, batch 256, AdamW 1e-3 (x 0.7 an epoch), two
training seeds: a linear head and an MLP (2 x 256 ReLU). On NGSIM val and test: accuracy,
recall left / right, top-label ECE of p_lat, at argmax and with the decision argmax(p x w)
(w = (1, w_left, w_right) chosen on val: the largest smaller recall at a val accuracy no lower
than the shipped head's; its probabilities softmax(logits + log w) for the ECE).

    python -m lab.hypotheses.lateral_heads.py [--mirror] --json OUT.json
"""
import argparse
import json
from dataclasses import replace

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from c2ftp.data.augment import mirror
from c2ftp.data.batches import Batch, load_split
from c2ftp.data.samples import SampleSet
from c2ftp.metrics.trajectory import calibration_error
from c2ftp.modules.slots import dense_to_slots
from c2ftp.training import checkpoint

def contexts(coarse, s: SampleSet):
    """-> (flattened context [N, 16 * 64], the shipped head's p_lat [N, 3])."""
    b = Batch.from_samples(s)
    flat, p = [], []
    with torch.no_grad():
        for i in range(0, len(s), 512):
            h, _, nb, m, _, _ = b.index(slice(i, i + 512)).tensors()
            c = coarse.context(h, *dense_to_slots(nb, m))
            flat.append(c.flatten(1))
            p.append(coarse.lat_head(c[:, -1]).softmax(-1))
    return torch.cat(flat), torch.cat(p)


def stats(logits, y, w=np.ones(3)):
    z = logits + np.log(w)[None]
    p = np.exp(z - z.max(1, keepdims=True))
    p /= p.sum(1, keepdims=True)
    hat = p.argmax(1)
    return {"acc": float(np.mean(hat == y)), "recall_left": float(np.mean(hat[y == 1] == 1)),
            "recall_right": float(np.mean(hat[y == 2] == 2)), "ece": calibration_error(p, y)}


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--mirror", action="store_true")
    ap.add_argument("--json", required=True)
    a = ap.parse_args()
    coarse, _ = checkpoint.build_model(checkpoint.load("models/edge/joint.pt"))
    tr = load_split(["data/metric", "data/commonroad", "data/mona"], "train")
    x, _ = contexts(coarse, tr)
    y = tr.lat.astype(np.int64)
    if a.mirror:
        h, f, nb, m, lat = mirror(tr.hist, tr.fut, tr.nbrs, tr.nbrs_mask, tr.lat)
        xm, _ = contexts(coarse, replace(tr, hist=h, fut=f, nbrs=nb, nbrs_mask=m, lat=lat))
        x, y = torch.cat([x, xm]), np.concatenate([y, lat.astype(np.int64)])
    yt = torch.from_numpy(y)
    ev = {n: SampleSet.load(f"data/metric/{n}.npz") for n in ("val", "test")}
    feats = {n: contexts(coarse, s) for n, s in ev.items()}
    out = {"mirror": a.mirror, "shipped": {n: stats(np.log(feats[n][1].numpy()), ev[n].lat) for n in ev}, "heads": []}
    print("shipped head", out["shipped"], flush=True)
    floor = out["shipped"]["val"]["acc"]  # the accuracy a weighted decision must keep on val
    d = x.shape[1]
    makers = {"linear": lambda: nn.Linear(d, 3),
              "mlp 2 x 256": lambda: nn.Sequential(nn.Linear(d, 256), nn.ReLU(), nn.Linear(256, 256), nn.ReLU(), nn.Linear(256, 3))}
    for name, make in makers.items():
        for seed in (0, 1):
            torch.manual_seed(seed)
            head = make()
            opt = torch.optim.AdamW(head.parameters(), lr=1e-3, weight_decay=1e-4)
            for _ in range(5):
                perm = torch.randperm(len(x))
                for i in range(0, len(x), 256):
                    idx = perm[i:i + 256]
                    loss = F.cross_entropy(head(x[idx]), yt[idx])
                    opt.zero_grad()
                    loss.backward()
                    opt.step()
                for g in opt.param_groups:
                    g["lr"] *= 0.7
            with torch.no_grad():
                lg = {n: head(feats[n][0]).numpy() for n in ev}
            best = None
            for wl in np.arange(1, 8.01, 0.25):
                for wr in np.arange(1, 8.01, 0.25):
                    r = stats(lg["val"], ev["val"].lat, np.array([1, wl, wr]))
                    score = min(r["recall_left"], r["recall_right"])
                    if r["acc"] >= floor and (best is None or score > best[0]):
                        best = (score, float(wl), float(wr))
            w = np.array([1, best[1], best[2]])
            row = {"head": name, "seed": seed, "w": w.tolist(),
                   "argmax": {n: stats(lg[n], ev[n].lat) for n in ev},
                   "weighted": {n: stats(lg[n], ev[n].lat, w) for n in ev}}
            out["heads"].append(row)
            print(json.dumps(row), flush=True)
    with open(a.json, "w") as fh:
        json.dump(out, fh, indent=1)


if __name__ == "__main__":
    main()
