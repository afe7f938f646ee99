"""Pilot (issue 22): K learned hypotheses on the coarse module's interaction context.

The question the final run left: does the spatial-temporal interaction encoder beat the WTA
MLP peer when it, too, emits K trajectories trained winner-takes-all, instead of a 6-mode
Gaussian mixture sampled K times? A head on the encoder's context C [B, 16, D] (flattened)
-> ``--layers`` x ``--hidden`` ReLU -> K per-step residual velocities integrated on top of
constant velocity (as the peer's) + K logits. Loss: the peer's (winner's ADE + the logits'
cross-entropy on the winner) + the maneuver heads' cross-entropy. The encoder starts from
``--init`` (a coarse/joint checkpoint) and is trained with it (``--freeze``: head only).

Scored on the seeded validation subsets of lab/recipe/study.py (3,000 per domain,
CommonRoad all 184), minADE / minFDE @ 5 s / MR@2m of the K hypotheses, beside the WTA
peer checkpoints given by ``--peers`` on the same samples.

    python -m lab.hypotheses.study --out runs/hyp_a --epochs 6
"""
from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from c2ftp.data.augment import Augment
from c2ftp.data.batches import Batch, load_split
from c2ftp.data.samples import SampleSet
from c2ftp.metrics.kinematic_grid import miss_rate
from c2ftp.metrics.trajectory import min_ade_fde
from c2ftp.modules.slots import dense_to_slots
from c2ftp.modules.wta import integrate, relu_mlp
from c2ftp.training import checkpoint
from c2ftp_runtime.io import atomic_write_json
from lab.common import val_subsets  # the same validation subsets

class HypothesisHead(nn.Module):
    def __init__(self, coarse, k: int, hidden: int, layers: int):
        super().__init__()
        self.coarse, self.k = coarse, k
        spec = coarse.spec
        self.num_fut, self.dt_s = spec.num_fut_steps, spec.dt_s
        self.body = relu_mlp([spec.num_hist_steps * coarse.cfg.enc_dim] + [hidden] * layers)
        self.traj = nn.Linear(hidden, k * self.num_fut * 2)
        self.logit = nn.Linear(hidden, k)

    def forward(self, hist, nbrs, nbrs_mask):
        """-> (traj [B, K, 25, 2] metres, logits [B, K], p_lat [B, 3], p_lon [B, 2])."""
        ctx = self.coarse.context(hist, *dense_to_slots(nbrs, nbrs_mask))  # [B, T_h, D]
        last = ctx[:, -1]
        p_lat = self.coarse.lat_head(last).softmax(-1)
        p_lon = self.coarse.lon_head(last).softmax(-1)
        h = self.body(ctx.flatten(1))
        res = self.traj(h).view(-1, self.k, self.num_fut, 2)
        return integrate(hist, res, self.coarse.pos_scale, self.dt_s), self.logit(h), p_lat, p_lon


def load_pilot(run_dir) -> HypothesisHead:
    """A pilot run's best.pt (written by ``main``) as its model, eval mode."""
    ck = torch.load(Path(run_dir) / "best.pt", weights_only=False)
    coarse, _ = checkpoint.build_model(checkpoint.load(ck["args"]["init"]))
    model = HypothesisHead(coarse, ck["args"]["k"], ck["args"]["hidden"], ck["args"]["layers"])
    model.load_state_dict(ck["state_dict"])
    return model.eval()


def loss_terms(traj, logits, p_lat, p_lon, fut, lat, lon):
    ade = (traj - fut[:, None]).norm(dim=-1).mean(-1)  # [B, K]
    best = ade.detach().argmin(-1)
    reg = ade.gather(1, best[:, None]).mean()
    ce = F.cross_entropy(logits, best)
    man = F.nll_loss(p_lat.clamp_min(1e-9).log(), lat) + F.nll_loss(p_lon.clamp_min(1e-9).log(), lon)
    return reg + ce + man, reg.detach()


@torch.no_grad()
def predict(model, s: SampleSet, batch: int = 512):
    """The K trajectories [N, K, 25, 2] of a model returning (traj, logits, ...) (the pilot's head or the peer)."""
    model.eval()
    b = Batch.from_samples(s)
    out = []
    for i in range(0, len(s), batch):
        h, _, nb, m, _, _ = b.index(slice(i, i + batch)).tensors()
        out.append(model(h, nb, m)[0].numpy())
    return np.concatenate(out)


def score(traj, s: SampleSet) -> dict:
    ade, fde = min_ade_fde(traj, s.fut)
    return {"minADE": float(ade[-1]), "minFDE": float(fde[-1]), "MR": miss_rate(traj, s.fut),
            "minADE_1s": float(ade[0])}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", required=True)
    ap.add_argument("--init", default="models/edge/joint.pt")
    ap.add_argument("--epochs", type=int, default=6)
    ap.add_argument("--k", type=int, default=20)
    ap.add_argument("--hidden", type=int, default=512)
    ap.add_argument("--layers", type=int, default=2)
    ap.add_argument("--lr", type=float, default=1e-3)
    ap.add_argument("--encoder-lr", type=float, default=3e-4)
    ap.add_argument("--freeze", action="store_true")
    ap.add_argument("--cr-repeat", type=int, default=4)
    ap.add_argument("--max", type=int, default=3000)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--peers", nargs="*", default=[f"models/edge/wta/seed{i}/wta.pt" for i in range(3)])
    a = ap.parse_args(argv)
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    torch.manual_seed(a.seed)
    coarse, _ = checkpoint.build_model(checkpoint.load(a.init))
    model = HypothesisHead(coarse, a.k, a.hidden, a.layers)
    sets = val_subsets(a.max)
    log = {"args": vars(a), "epochs": [], "peers": {}}
    for p in a.peers:
        if Path(p).exists():
            peer, _ = checkpoint.build_model(checkpoint.load(p))
            log["peers"][p] = {n: score(predict(peer, s), s) for n, s in sets.items()}
            print("peer", p, {n: round(r["minFDE"], 3) for n, r in log["peers"][p].items()}, flush=True)
    train = load_split(["data/metric", "data/mona"] + ["data/commonroad"] * a.cr_repeat, "train")
    tb = Batch.from_samples(train)
    aug = Augment(0.5, 0.15, 0.3)
    enc_params = [p for n, p in model.named_parameters() if n.startswith("coarse.")]
    head_params = [p for n, p in model.named_parameters() if not n.startswith("coarse.")]
    groups = [{"params": head_params, "lr": a.lr}]
    if not a.freeze:
        groups.append({"params": enc_params, "lr": a.encoder_lr})
    else:
        for p in enc_params:
            p.requires_grad_(False)
    opt = torch.optim.Adam(groups)
    base = [g["lr"] for g in opt.param_groups]
    rng = np.random.default_rng(a.seed)
    steps_per_epoch = len(train) // 128
    total = steps_per_epoch * a.epochs
    step = 0
    best = math.inf
    for ep in range(1, a.epochs + 1):
        model.train()
        t0 = time.time()
        perm = rng.permutation(len(train))
        run_reg = 0.0
        for i in range(steps_per_epoch):
            for g, lr0 in zip(opt.param_groups, base):
                g["lr"] = lr0 * (0.02 + 0.98 * 0.5 * (1 + math.cos(math.pi * step / total)))
            bt = aug(tb.index(torch.from_numpy(perm[i * 128:(i + 1) * 128])), rng)
            h, f, nb, m, lat, lon = bt.tensors()
            traj, logits, p_lat, p_lon = model(h, nb, m)
            loss, reg = loss_terms(traj, logits, p_lat, p_lon, f, lat, lon)
            opt.zero_grad()
            loss.backward()
            nn.utils.clip_grad_norm_(model.parameters(), 10.0)
            opt.step()
            step += 1
            run_reg += reg.item()
            if i % 100 == 0:
                print(f"epoch {ep} step {i}/{steps_per_epoch} reg {run_reg / (i + 1):.3f} {time.time() - t0:.0f}s", flush=True)
        res = {n: score(predict(model, s), s) for n, s in sets.items()}
        mean_fde = float(np.mean([r["minFDE"] for r in res.values()]))
        log["epochs"].append({"epoch": ep, "train_reg": run_reg / steps_per_epoch, "seconds": time.time() - t0, "val": res})
        print(f"epoch {ep}", {n: (round(r["minADE"], 3), round(r["minFDE"], 3), round(100 * r["MR"], 1)) for n, r in res.items()}, flush=True)
        torch.save({"state_dict": model.state_dict(), "args": vars(a), "epoch": ep}, out / "last.pt")
        if mean_fde < best:
            best = mean_fde
            torch.save({"state_dict": model.state_dict(), "args": vars(a), "epoch": ep}, out / "best.pt")
        atomic_write_json(out / "log.json", log)
    return 0


if __name__ == "__main__":
    sys.exit(main())
