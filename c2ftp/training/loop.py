"""The epoch loop shared by every stage: Adam with step decay or a cosine schedule,
gradient clipping, validation each epoch, best checkpoint by the validation metric, early
stopping on it, atomic checkpoints, resume, a CSV log and a loss-curve PNG. Under torchrun
it runs DistributedDataParallel."""
from __future__ import annotations

import csv
import io
import os
import time
from pathlib import Path

import numpy as np
import torch
from torch import nn

from c2ftp.config import LR_SCHEDULES, ConfigError, Preset
from c2ftp.data.batches import Batch
from c2ftp.io import atomic_write_bytes, write_png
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
    write_png(fig, run_dir / f"{stage}_loss.png", dpi=110)


COSINE_FLOOR = 0.02  # the cosine schedule ends at this fraction of the initial rate


def make_scheduler(opt, kind: str, epochs: int, decay_every: int, decay: float):
    """"step": x ``decay`` every ``decay_every`` epochs; "cosine": half a cosine from the
    initial rate to COSINE_FLOOR x it over ``epochs`` (stepped once per epoch)."""
    if kind == "step":
        return torch.optim.lr_scheduler.StepLR(opt, step_size=max(1, decay_every), gamma=decay)
    if kind == "cosine":
        lr0 = opt.param_groups[0]["lr"]
        return torch.optim.lr_scheduler.CosineAnnealingLR(opt, T_max=max(1, epochs - 1),
                                                          eta_min=COSINE_FLOOR * lr0)
    raise ValueError(f"lr_schedule={kind!r}; expected one of {LR_SCHEDULES}")


def epochs_since_best(rows: list[dict], select_from_epoch: int) -> int:
    """Epochs run since the best selectable validation metric (0 if none is selectable yet)."""
    vals = [r["val_metric"] for r in rows[select_from_epoch:]]
    if not vals:
        return 0
    return len(vals) - 1 - int(np.argmin(vals))


def differences(old, new, path: str = ""):
    """(path, old, new) for each leaf where two nested dicts differ (a missing key reads None)."""
    if isinstance(old, dict) and isinstance(new, dict):
        for k in list(old) + [k for k in new if k not in old]:
            yield from differences(old.get(k), new.get(k), f"{path}.{k}" if path else str(k))
    elif old != new:
        yield path, old, new


def check_resumable(last_file: Path, ck: dict, payload: dict) -> None:
    """--resume goes on with the run in ``last_file`` only when this command describes the same
    run: every entry of ``payload`` (preset, data with its repeats, seed, ...) that the
    checkpoint stores is equal; else ConfigError naming each setting that differs. A top-level
    entry the checkpoint predates is not compared; a preset setting it predates reads as the
    setting's default (what loading that checkpoint gives)."""
    stored, given = {k: ck[k] for k in payload if k in ck}, {k: payload[k] for k in payload if k in ck}
    if isinstance(stored.get("preset"), dict):
        stored["preset"] = Preset.from_dict(stored["preset"]).to_dict()
    differ = list(differences(stored, given))
    if differ:
        shown = "; ".join(f"{p}: the run's {o!r}, this command's {n!r}" for p, o, n in differ)
        raise ConfigError(f"--resume: {last_file} is a run with other settings ({shown}); expected the "
                          f"command that started it (its --preset, --data, --repeat, --train-set, --model-set, "
                          f"--batch-size, --max-train-samples, --init and --seed), or a new --out")


def fit(*, stage: str, objective: nn.Module, model: nn.Module, model_kind: str, train: Batch,
        validate, epochs: int, lr: float, batch_size: int, samples_per_epoch: int,
        decay_every: int, decay: float, grad_clip: float, weight_decay: float, run_dir: Path,
        payload: dict, seed: int, device, resume: bool, quiet: bool = False,
        on_epoch_start=None, select_from_epoch: int = 0, lr_schedule: str = "step",
        patience: int = 0, augment=None):
    """Train ``model`` (the module saved) by minimising ``objective`` (which wraps it).

    ``validate(model) -> float`` (lower is better). Checkpoints: RUN_DIR/<stage>.pt (best)
    and RUN_DIR/<stage>.last.pt (for --resume). ``patience`` > 0 stops once that many epochs
    (from ``select_from_epoch`` on) have not improved the best validation metric.
    """
    rank, world = dist_info()
    run_dir = Path(run_dir)
    run_dir.mkdir(parents=True, exist_ok=True)
    torch.manual_seed(seed + rank)
    objective.to(device)
    params = [p for p in objective.parameters() if p.requires_grad]
    opt = torch.optim.Adam(params, lr=lr, weight_decay=weight_decay)
    sched = make_scheduler(opt, lr_schedule, epochs, decay_every, decay)
    best_file = run_dir / checkpoint.STAGE_FILES[stage]
    last_file = run_dir / f"{stage}.last.pt"
    start, best, rows = 0, float("inf"), []
    if resume and last_file.exists():
        ck = checkpoint.load(last_file)
        check_resumable(last_file, ck, payload)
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
        if patience and epochs_since_best(rows, select_from_epoch) >= patience:
            if rank == 0:  # said even with --quiet: the log alone would just end
                print(f"{stage}: stopped early after epoch {epoch} (no better validation metric "
                      f"in {patience} epochs)", flush=True)
            break
        t0 = time.perf_counter()
        lr_now = opt.param_groups[0]["lr"]  # the rate this epoch trains with
        if on_epoch_start is not None:
            on_epoch_start(epoch)
        perm = rng.permutation(n)
        if samples_per_epoch and samples_per_epoch < n:
            perm = perm[:samples_per_epoch]
        perm = perm[rank::world]
        aug_rng = np.random.default_rng([seed, epoch, rank])
        steps = max(1, len(perm) // batch_size)
        objective.train()
        losses = []
        with progress(total=steps, desc=f"{stage} {epoch + 1}/{epochs}", disable=quiet or rank) as bar:
            for i in range(steps):
                b = train.index(torch.from_numpy(perm[i * batch_size:(i + 1) * batch_size]))
                if augment is not None:
                    b = augment(b, aug_rng)
                b = b.to(device)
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
               "lr": lr_now, "seconds": round(time.perf_counter() - t0, 2)}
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
