"""The epoch loop (c2ftp/training/loop.py) on a one-parameter model and a batch set that
records what it was asked for: which samples each epoch draws and in what batches, that the
best checkpoint is the best selectable epoch, that the log says what ran, that a resumed run
draws the epochs an uninterrupted one would, and that gradients are clipped."""
from __future__ import annotations

import csv

import numpy as np
import pytest
import torch

from c2ftp.config import ConfigError
from c2ftp.training import checkpoint
from c2ftp.training.loop import fit


class Recording:
    """The Batch methods ``fit`` uses over n samples; every index drawn is recorded."""

    def __init__(self, n, log):
        self.n, self.log, self.idx = n, log, None

    def __len__(self):
        return self.n

    def index(self, idx):
        b = Recording(self.n, self.log)
        b.idx = idx.tolist()
        self.log.append(b.idx)
        return b

    def to(self, device):
        return self

    def tensors(self):
        return (torch.tensor(self.idx, dtype=torch.float32),)


class Quadratic(torch.nn.Module):
    """loss = scale x (w - 1)^2 (its gradient at w = 0 is -2 scale)."""

    def __init__(self, scale=1.0):
        super().__init__()
        self.w = torch.nn.Parameter(torch.zeros(1))
        self.scale = scale

    def forward(self, idx):
        return self.scale * ((self.w - 1.0) ** 2).sum()


def kw(tmp_path, model, train, vals, **over):
    it = iter(vals)
    base = dict(stage="vlstm", objective=model, model=model, model_kind="vlstm", train=train,
                validate=lambda m: next(it), epochs=len(vals), lr=0.1, batch_size=4, samples_per_epoch=0,
                decay_every=10, decay=0.5, grad_clip=0.0, weight_decay=0.0, run_dir=tmp_path, payload={"tag": 7},
                seed=3, device="cpu", resume=False, quiet=True)
    return dict(base, **over)


def test_each_epoch_draws_a_permutation_in_full_batches(tmp_path):
    log = []
    fit(**kw(tmp_path, Quadratic(), Recording(10, log), [1.0, 1.0]))
    assert len(log) == 4  # 10 samples in batches of 4: 2 full batches per epoch (the rest waits)
    assert all(len(b) == 4 for b in log)
    for ep in (log[0] + log[1], log[2] + log[3]):
        assert len(set(ep)) == 8 and set(ep) <= set(range(10))
    assert log[0] + log[1] != log[2] + log[3]  # a fresh permutation each epoch


def test_samples_per_epoch_caps_the_draw(tmp_path):
    log = []
    fit(**kw(tmp_path, Quadratic(), Recording(40, log), [1.0], samples_per_epoch=12))
    assert len(log) == 3 and len({i for b in log for i in b}) == 12


def test_an_epoch_smaller_than_a_batch_still_takes_one_step(tmp_path):
    log = []
    fit(**kw(tmp_path, Quadratic(), Recording(3, log), [1.0]))
    assert len(log) == 1


def test_best_checkpoint_is_the_best_selectable_epoch_and_last_holds_the_optimizer(tmp_path):
    model = Quadratic()
    rows = fit(**kw(tmp_path, model, Recording(8, []), [0.1, 5.0, 2.0, 2.0, 3.0], select_from_epoch=1))
    best = checkpoint.load(tmp_path / "vlstm.pt")
    # 0.1 (epoch 0) is not selectable; of the tie at 2.0 the first epoch stays
    assert best["epoch"] == 2 and best["best_metric"] == 2.0 and best["tag"] == 7
    assert best["model_kind"] == "vlstm" and best["stage"] == "vlstm" and len(best["history"]) == 3
    last = checkpoint.load(tmp_path / "vlstm.last.pt")
    assert last["epoch"] == 4 and last["best_metric"] == 2.0 and "optimizer" in last and "lr_scheduler" in last
    assert [r["epoch"] for r in rows] == [1, 2, 3, 4, 5]


def test_a_run_with_no_selectable_epoch_still_leaves_a_best_checkpoint(tmp_path):
    fit(**kw(tmp_path, Quadratic(), Recording(8, []), [1.0, 2.0], select_from_epoch=5))
    ck = checkpoint.load(tmp_path / "vlstm.pt")
    assert ck["epoch"] == 1 and ck["best_metric"] == float("inf") and len(ck["history"]) == 2
    assert (ck["model_kind"], ck["stage"], ck["tag"]) == ("vlstm", "vlstm", 7) and set(ck["state_dict"]) == {"w"}


def test_log_rows_hold_the_rate_each_epoch_trained_with(tmp_path):
    rows = fit(**kw(tmp_path, Quadratic(), Recording(8, []), [3.0, 2.0, 1.0], decay_every=1, decay=0.5))
    assert [r["lr"] for r in rows] == pytest.approx([0.1, 0.05, 0.025])
    with open(tmp_path / "vlstm_log.csv") as f:
        got = list(csv.DictReader(f))
    assert [float(r["val_metric"]) for r in got] == [3.0, 2.0, 1.0] and [int(r["epoch"]) for r in got] == [1, 2, 3]
    assert float(got[0]["train_loss"]) == pytest.approx(rows[0]["train_loss"])


def test_train_loss_is_the_mean_over_the_epochs_steps(tmp_path):
    """Plain SGD-like check: the first step's loss is (0 - 1)^2 = 1 and w moves towards 1, so
    the epoch's mean loss lies strictly between the last step's and 1."""
    rows = fit(**kw(tmp_path, Quadratic(), Recording(16, []), [1.0], lr=0.1))
    assert 0.5 < rows[0]["train_loss"] < 1.0


def test_gradients_are_clipped_to_the_norm(tmp_path):
    """Adam (lr 0.1) on (w - 1)^2 x 1e6 from w = 0, two steps. Clipped to norm 1 the gradient
    is -1 both times, and Adam's step is exactly lr each time: w = 0.2. Unclipped it falls from
    -2e6 to -1.8e6 and the second step is lr x m_hat / sqrt(v_hat) = 0.1 x 1.8947 / 1.9026:
    w = 0.19959 (by hand, beta 0.9 / 0.999)."""
    a, b = Quadratic(scale=1e6), Quadratic(scale=1e6)
    fit(**kw(tmp_path / "a", a, Recording(8, []), [1.0], grad_clip=1.0))
    fit(**kw(tmp_path / "b", b, Recording(8, []), [1.0]))
    assert a.w.item() == pytest.approx(0.2, rel=1e-5)
    assert b.w.item() == pytest.approx(0.19959, rel=2e-5)


def test_resume_draws_the_epochs_an_uninterrupted_run_draws(tmp_path):
    whole = []
    fit(**kw(tmp_path / "whole", Quadratic(), Recording(12, whole), [3.0, 2.0, 1.0]))
    part = []
    fit(**kw(tmp_path / "part", Quadratic(), Recording(12, part), [3.0]))
    m = Quadratic()
    fit(**kw(tmp_path / "part", m, Recording(12, part), [9.0, 2.0, 1.0], resume=True))
    assert part == whole
    assert checkpoint.load(tmp_path / "part" / "vlstm.last.pt")["history"][0]["val_metric"] == 3.0


def test_hooks_see_every_epoch_and_augment_gets_a_seeded_generator(tmp_path):
    seen, draws = [], []

    def augment(b, rng):
        draws.append(rng.integers(1 << 30))
        return b

    fit(**kw(tmp_path / "a", Quadratic(), Recording(8, []), [1.0, 1.0], on_epoch_start=seen.append, augment=augment))
    assert seen == [0, 1] and len(draws) == 4
    again = []
    fit(**kw(tmp_path / "b", Quadratic(), Recording(8, []), [1.0, 1.0],
             augment=lambda b, rng: again.append(rng.integers(1 << 30)) or b))
    assert again == draws and draws[0] != draws[2]  # per epoch, reproducible


def test_weight_decay_reaches_the_optimizer(tmp_path):
    a, b = Quadratic(), Quadratic()
    fit(**kw(tmp_path / "a", a, Recording(8, []), [1.0]))
    fit(**kw(tmp_path / "b", b, Recording(8, []), [1.0], weight_decay=10.0))
    assert a.w.item() != pytest.approx(b.w.item(), rel=1e-4)
    assert np.isfinite(b.w.item())


def test_distributed_setup_under_torchrun_env(monkeypatch):
    """WORLD_SIZE 2 (as torchrun sets it): the process group starts once, gloo without CUDA,
    and the rank is the group's; WORLD_SIZE 1 or unset: no group, rank 0."""
    from c2ftp.training import loop
    calls = []
    monkeypatch.setattr(torch.distributed, "is_initialized", lambda: bool(calls))
    monkeypatch.setattr(torch.distributed, "init_process_group", lambda backend: calls.append(backend))
    monkeypatch.setattr(torch.distributed, "get_rank", lambda: 1)
    monkeypatch.setattr(torch.cuda, "is_available", lambda: False)
    monkeypatch.delenv("WORLD_SIZE", raising=False)
    assert loop.dist_info() == (0, 1) and calls == []
    monkeypatch.setenv("WORLD_SIZE", "1")
    assert loop.dist_info() == (0, 1) and calls == []
    monkeypatch.setenv("WORLD_SIZE", "2")
    assert loop.dist_info() == (1, 2) and calls == ["gloo"]
    assert loop.dist_info() == (1, 2) and calls == ["gloo"]  # started once
    calls.clear()
    monkeypatch.setattr(torch.cuda, "is_available", lambda: True)
    loop.dist_info()
    assert calls == ["nccl"]


def test_the_loss_curve_plots_both_series_by_epoch(tmp_path, monkeypatch):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from c2ftp.training.loop import write_log
    made = []
    real = plt.subplots

    def spy(*a, **k):
        fig, ax = real(*a, **k)
        made.append((fig, ax, k))
        return fig, ax
    monkeypatch.setattr(plt, "subplots", spy)
    rows = [{"epoch": 1, "train_loss": 3.0, "val_metric": 2.5, "lr": 0.1, "seconds": 1.0},
            {"epoch": 2, "train_loss": 2.0, "val_metric": 2.25, "lr": 0.1, "seconds": 1.0}]
    write_log(tmp_path, "joint", rows)
    (fig, ax, kw), = made
    assert kw["figsize"] == (6, 3.5)
    train, val = ax.lines
    assert list(train.get_xdata()) == [1, 2] and list(train.get_ydata()) == [3.0, 2.0]
    assert list(val.get_xdata()) == [1, 2] and list(val.get_ydata()) == [2.5, 2.25]
    assert (train.get_marker(), train.get_linestyle(), val.get_marker(), val.get_linestyle()) == ("o", "-", "s", "-")
    assert [t.get_text() for t in ax.get_legend().get_texts()] == ["train loss", "validation metric"]
    assert ax.get_xlabel() == "epoch" and ax.get_title() == "joint training"
    png = (tmp_path / "joint_loss.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and int.from_bytes(png[16:20], "big") == 660  # 6 in at 110 dpi
    assert (tmp_path / "joint_log.csv").read_text().splitlines()[0] == "epoch,train_loss,val_metric,lr,seconds"


def test_defaults_say_each_epoch_and_select_from_the_first(tmp_path, capsys):
    model = Quadratic()
    it = iter([0.5, 2.0])
    rows = fit(stage="vlstm", objective=model, model=model, model_kind="vlstm", train=Recording(8, []),
               validate=lambda m: next(it), epochs=2, lr=0.1, batch_size=4, samples_per_epoch=0, decay_every=10,
               decay=0.5, grad_clip=0.0, weight_decay=0.0, run_dir=tmp_path / "a" / "b", payload={}, seed=0,
               device="cpu", resume=False)
    out, err = capsys.readouterr()
    assert "vlstm epoch 1: train " in out and "val 0.5000" in out and "vlstm epoch 2: train " in out
    assert checkpoint.load(tmp_path / "a" / "b" / "vlstm.pt")["epoch"] == 0  # epoch 0 selectable by default
    assert "vlstm 1/2" in err and "vlstm 2/2" in err and "2/2" in err and "loss nan" not in err and "loss " in err
    assert isinstance(rows[0]["seconds"], float)


def test_quiet_prints_nothing_but_an_early_stop(tmp_path, capsys):
    fit(**kw(tmp_path, Quadratic(), Recording(8, []), [1.0, 2.0, 3.0, 4.0], patience=2))
    out, err = capsys.readouterr()
    assert out == "vlstm: stopped early after epoch 3 (no better validation metric in 2 epochs)\n" and err == ""


def test_early_stopping_counts_from_the_selectable_epochs(tmp_path):
    rows = fit(**kw(tmp_path, Quadratic(), Recording(8, []), [0.1, 5.0, 4.0, 3.0, 2.5, 2.4], patience=2,
                    select_from_epoch=1))
    assert len(rows) == 6  # improving from epoch 1 on: epoch 0's 0.1 does not count


def test_validate_gets_the_model_and_a_fresh_run_ignores_an_old_last_checkpoint(tmp_path):
    model = Quadratic()
    seen = []
    base = kw(tmp_path, model, Recording(8, []), [1.0])
    base["validate"] = lambda m: (seen.append(m), 1.0)[1]
    fit(**base)
    assert seen == [model]
    rows = fit(**kw(tmp_path, Quadratic(), Recording(8, []), [2.0, 1.0]))  # same directory, resume=False
    assert [r["epoch"] for r in rows] == [1, 2] and [r["val_metric"] for r in rows] == [2.0, 1.0]  # both epochs run


def test_cosine_schedule_in_the_loop_ends_at_the_floor(tmp_path):
    from c2ftp.training.loop import COSINE_FLOOR
    rows = fit(**kw(tmp_path, Quadratic(), Recording(8, []), [3.0, 2.0, 1.0], lr_schedule="cosine"))
    assert rows[0]["lr"] == pytest.approx(0.1) and rows[-1]["lr"] == pytest.approx(COSINE_FLOOR * 0.1)


def test_resume_refuses_a_run_with_other_settings_and_keeps_it(tmp_path):
    """A --resume whose payload differs from the stored run's (here one preset setting, then the
    data) stops with the setting's path and both values, and the run's files stay as they were;
    a preset setting the run predates reads as its default; a top-level entry the checkpoint
    predates is not compared."""
    from dataclasses import replace

    from c2ftp.config import EDGE
    run = tmp_path / "run"
    preset = EDGE.to_dict()
    stored = {"preset": preset, "data": [{"dir": "a"}], "seed": 3}
    fit(**kw(run, Quadratic(), Recording(8, []), [3.0], payload=stored))
    before = (run / "vlstm.last.pt").read_bytes()
    other = dict(stored, preset=replace(EDGE, train=EDGE.train.override(coarse_lr=0.5)).to_dict())
    with pytest.raises(ConfigError) as e:
        fit(**kw(run, Quadratic(), Recording(8, []), [9.0, 1.0], payload=other, resume=True))
    assert f"--resume: {run / 'vlstm.last.pt'} is a run with other settings (preset.train.coarse_lr: the run's " \
        f"{EDGE.train.coarse.lr!r}, this command's 0.5);" in str(e.value)
    assert (run / "vlstm.last.pt").read_bytes() == before
    with pytest.raises(ConfigError, match=r"data: the run's \[\{'dir': 'a'\}\], this command's \[\{'dir': 'a', 'repeat': 2\}\]"):
        fit(**kw(run, Quadratic(), Recording(8, []), [9.0, 1.0], payload=dict(stored, data=[{"dir": "a", "repeat": 2}]), resume=True))
    older = tmp_path / "older"  # a run from before joint_near_weight existed
    fit(**kw(older, Quadratic(), Recording(8, []), [3.0], payload=stored))
    ck = checkpoint.load(older / "vlstm.last.pt")
    del ck["preset"]["train"]["joint_near_weight"]
    checkpoint.save(older / "vlstm.last.pt", ck)
    near = dict(stored, preset=replace(EDGE, train=EDGE.train.override(joint_near_weight=1.0)).to_dict())
    with pytest.raises(ConfigError, match=r"preset.train.joint_near_weight: the run's 0.0, this command's 1.0\)"):
        fit(**kw(older, Quadratic(), Recording(8, []), [9.0, 1.0], payload=near, resume=True))
    rows = fit(**kw(older, Quadratic(), Recording(8, []), [1.0, 9.0], payload=dict(stored, newer=1), resume=True))
    assert [r["val_metric"] for r in rows] == [3.0, 1.0]  # went on from epoch 1


def test_differences_names_each_leaf_and_a_subtree_against_a_value():
    from c2ftp.training.loop import differences
    old = {"a": {"b": 1, "c": [1, 2]}, "d": 2}
    new = {"a": {"b": 1, "c": [1, 3], "e": 4}, "d": {"f": 5}}
    assert list(differences(old, new)) == [("a.c", [1, 2], [1, 3]), ("a.e", None, 4), ("d", 2, {"f": 5})]
    assert list(differences(old, old)) == []
