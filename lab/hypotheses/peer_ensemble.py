"""Is 0.90 x the peer within the information of the inputs? Three peers (training seeds) pooled:
20 of their 60 hypotheses (top 7 / 7 / 6 by each peer's logits; or greedy farthest-point by endpoint
from the most probable), scored like the peer on the validation subsets."""
import sys, numpy as np, torch
from lab.hypotheses.study import score
from lab.common import val_subsets
from c2ftp.training import checkpoint
from c2ftp.data.batches import Batch
peers = [checkpoint.build_model(checkpoint.load(f"models/edge/wta/seed{i}/wta.pt"))[0] for i in range(3)]
def run(p, s):
    b = Batch.from_samples(s); t, l = [], []
    with torch.no_grad():
        for i in range(0, len(s), 512):
            h, _, nb, m, _, _ = b.index(slice(i, i + 512)).tensors(); a, c = p(h, nb, m); t.append(a.numpy()); l.append(c.softmax(-1).numpy())
    return np.concatenate(t), np.concatenate(l)
for name, s in val_subsets(3000).items():
    outs = [run(p, s) for p in peers]
    picks = []
    for (t, l), n in zip(outs, (7, 7, 6)):
        o = np.argsort(-l, 1)[:, :n]; picks.append(np.take_along_axis(t, o[:, :, None, None], 1))
    top = np.concatenate(picks, 1)
    allt = np.concatenate([t for t, _ in outs], 1); allp = np.concatenate([l for _, l in outs], 1) / 3
    # greedy farthest point on the endpoints, starting from the most probable
    n = len(s); sel = np.zeros((n, 20), int); sel[:, 0] = allp.argmax(1)
    end = allt[:, :, -1]; d = np.linalg.norm(end - end[np.arange(n), sel[:, 0]][:, None], axis=-1)
    for k in range(1, 20):
        sel[:, k] = d.argmax(1); d = np.minimum(d, np.linalg.norm(end - end[np.arange(n), sel[:, k]][:, None], axis=-1))
    fps = np.take_along_axis(allt, sel[:, :, None, None], 1)
    print(name, "top-7/7/6", {k: round(v, 3) for k, v in score(top, s).items()}, "farthest", {k: round(v, 3) for k, v in score(fps, s).items()},
          "all 60 (K=60)", {k: round(v, 3) for k, v in score(allt, s).items()}, flush=True)
