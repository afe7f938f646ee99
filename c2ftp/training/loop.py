"""The epoch loop shared by every stage: Adam with step decay, gradient clipping,
validation each epoch, best checkpoint by the validation metric, atomic checkpoints,
resume, a CSV log and a loss-curve PNG. Under torchrun it runs DistributedDataParallel."""
from __future__ import annotations

import csv
import io
import os
import time
from pathlib import Path

import numpy as np
import torch
from torch import nn

from c2ftp.data.batches import Batch
from c2ftp.io import atomic_write_bytes
from c2ftp.progress import progress

from . import checkpoint


def dist_info():
    world = int(os.environ.get("WORLD_SIZE", "1"))
    if world > 1 and not torch.distributed.is_initialized():
        backend = "nccl" if torch.cuda.is_available() else "gloo"
        torch.distributed.init_process_group(backend)
    rank = torch.distributed.get_rank() if world > 1 else 0
    return rank, world


def write_log(run_dir: Path, stage: str, rows: list[dict]):
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=list(rows[0]))
    w.writeheader()
    w.writerows(rows)
    atomic_write_bytes(run_dir / f"{stage}_log.csv", buf.getvalue().encode())
    try:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        return
    fig, ax = plt.subplots(figsize=(6, 3.5))
    ep = [r["epoch"] for r in rows]
    ax.plot(ep, [r["train_loss"] for r in rows], "o-", label="train loss")
    ax.plot(ep, [r["val_metric"] for r in rows], "s-", label="validation metric")
    ax.set_xlabel("epoch"); ax.set_title(f"{stage} training"); ax.legend(); ax.grid(alpha=0.3)
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110)
    plt.close(fig)
    atomic_write_bytes(run_dir / f"{stage}_loss.png", buf.getvalue())


def fit(*, stage: str, objective: nn.Module, model: nn.Module, model_kind: str, train: Batch,
        validate, epochs: int, lr: float, batch_size: int, samples_per_epoch: int,
        decay_every: int, decay: float, grad_clip: float, weight_decay: float, run_dir: Path,
        payload: dict, seed: int, device, resume: bool, quiet: bool = False,
        on_epoch_start=None, select_from_epoch: int = 0):
    """Train ``model`` (the module saved) by minimising ``objective`` (which wraps it).

    ``validate(model) -> float`` (lower is better). Checkpoints: RUN_DIR/<stage>.pt (best)
    and RUN_DIR/<stage>.last.pt (for --resume).
    """
    rank, world = dist_info()
    run_dir = Path(run_dir)
    run_dir.mkdir(parents=True, exist_ok=True)
    torch.manual_seed(seed + rank)
    objective.to(device)
    params = [p for p in objective.parameters() if p.requires_grad]
    opt = torch.optim.Adam(params, lr=lr, weight_decay=weight_decay)
    sched = torch.optim.lr_scheduler.StepLR(opt, step_size=max(1, decay_every), gamma=decay)
    best_file = run_dir / checkpoint.STAGE_FILES[stage]
    last_file = run_dir / f"{stage}.last.pt"
    start, best, rows = 0, float("inf"), []
    if resume and last_file.exists():
        ck = checkpoint.load(last_file)
        model.load_state_dict(ck["state_dict"])
        opt.load_state_dict(ck["optimizer"])
        sched.load_state_dict(ck["lr_scheduler"])
        start, best, rows = ck["epoch"] + 1, ck["best_metric"], ck["history"]
    wrapped = objective
    if world > 1:
        wrapped = nn.parallel.DistributedDataParallel(objective, find_unused_parameters=True)
    rng = np.random.default_rng(seed)
    for _ in range(start):
        rng.permutation(len(train))  # keep the epoch sequence identical on resume
    n = len(train)
    for epoch in range(start, epochs):
        t0 = time.perf_counter()
        if on_epoch_start is not None:
            on_epoch_start(epoch)
        perm = rng.permutation(n)
        if samples_per_epoch and samples_per_epoch < n:
            perm = perm[:samples_per_epoch]
        perm = perm[rank::world]
        steps = max(1, len(perm) // batch_size)
        objective.train()
        losses = []
        with progress(total=steps, desc=f"{stage} {epoch + 1}/{epochs}", disable=quiet or rank) as bar:
            for i in range(steps):
                b = train.index(torch.from_numpy(perm[i * batch_size:(i + 1) * batch_size])).to(device)
                loss = wrapped(*b.tensors())
                opt.zero_grad(set_to_none=True)
                loss.backward()
                if grad_clip:
                    nn.utils.clip_grad_norm_(params, grad_clip)
                opt.step()
                losses.append(float(loss.detach()))
                bar.update(1)
                bar.set_postfix_str(f"loss {np.mean(losses[-50:]):.4f}")
        sched.step()
        objective.eval()
        with torch.no_grad():
            val = float(validate(model))
        row = {"epoch": epoch + 1, "train_loss": float(np.mean(losses)), "val_metric": val,
               "lr": opt.param_groups[0]["lr"], "seconds": round(time.perf_counter() - t0, 2)}
        rows.append(row)
        if rank == 0:
            if not quiet:
                print(f"{stage} epoch {epoch + 1}: train {row['train_loss']:.4f} val {val:.4f} "
                      f"({row['seconds']:.0f} s)", flush=True)
            base = dict(payload, model_kind=model_kind, stage=stage, epoch=epoch,
                        state_dict=model.state_dict(), history=rows)
            if epoch >= select_from_epoch and val < best:
                best = val
                checkpoint.save(best_file, dict(base, best_metric=best))
            checkpoint.save(last_file, dict(base, best_metric=best, optimizer=opt.state_dict(),
                                            lr_scheduler=sched.state_dict()))
            write_log(run_dir, stage, rows)
    if rank == 0 and not best_file.exists():
        checkpoint.save(best_file, dict(payload, model_kind=model_kind, stage=stage, epoch=epochs - 1,
                                        state_dict=model.state_dict(), history=rows, best_metric=best))
    return rows
