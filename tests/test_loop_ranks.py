"""The epoch loop's bar, clock and seeds, and what a second process under torchrun does
(c2ftp/training/loop.py): the progress bar counts the epoch's steps and shows the mean of
the last 50 losses; an epoch's seconds are read off the clock; torch is seeded with seed +
rank; rank 1 of 2 trains on every other sample of the permutation, wrapped in
DistributedDataParallel, and neither prints nor saves; a parameter no step touches is left
alone by Adam (gradients set to None, not zero)."""
from __future__ import annotations

import numpy as np
import pytest
import torch

from c2ftp.training import loop
from c2ftp.training.loop import fit
from tests.test_loop import Quadratic, Recording, kw


class Scripted(torch.nn.Module):
    """loss_i = values[i] + 0 x w: the loop's losses are known by construction."""

    def __init__(self, values):
        super().__init__()
        self.w = torch.nn.Parameter(torch.zeros(1))
        self.values, self.i = list(values), 0

    def forward(self, idx):
        v = self.values[self.i]
        self.i += 1
        return self.w.sum() * 0.0 + v


class Draws(Quadratic):
    """Quadratic that records one torch.rand draw per step: what the global seed gave."""

    def __init__(self):
        super().__init__()
        self.drawn = []

    def forward(self, idx):
        self.drawn.append(float(torch.rand(1)))
        return super().forward(idx)


class Bar:
    """progress()'s stand-in: records what the loop asked for."""

    def __init__(self, log, **kwargs):
        self.log, self.kwargs, self.updates, self.postfix = log, kwargs, [], []
        log.append(self)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        return False

    def update(self, n):
        self.updates.append(n)

    def set_postfix_str(self, s):
        self.postfix.append(s)


def test_the_bar_counts_steps_and_shows_the_last_50_losses(tmp_path, monkeypatch):
    bars = []
    monkeypatch.setattr(loop, "progress", lambda **k: Bar(bars, **k))
    values = [float(i) for i in range(60)]
    model = Scripted(values)
    fit(**kw(tmp_path, model, Recording(60, []), [1.0], batch_size=1, quiet=False))
    (bar,) = bars
    assert bar.kwargs == {"total": 60, "desc": "vlstm 1/1", "disable": False}
    assert bar.updates == [1] * 60
    assert bar.postfix[0] == "loss 0.0000" and bar.postfix[1] == "loss 0.5000"
    assert bar.postfix[-1] == f"loss {np.mean(values[10:]):.4f}" == "loss 34.5000"


def test_the_bar_is_off_when_quiet_and_its_total_is_the_steps_not_the_epochs(tmp_path, monkeypatch):
    bars = []
    monkeypatch.setattr(loop, "progress", lambda **k: Bar(bars, **k))
    fit(**kw(tmp_path, Quadratic(), Recording(12, []), [1.0, 1.0]))  # 3 steps of 4, 2 epochs
    assert [b.kwargs for b in bars] == [{"total": 3, "desc": "vlstm 1/2", "disable": True},
                                        {"total": 3, "desc": "vlstm 2/2", "disable": True}]


def test_an_epochs_seconds_are_read_off_the_clock(tmp_path, monkeypatch, capsys):
    ticks = iter([100.0, 101.23456, 200.0, 202.5])

    class Clock:
        @staticmethod
        def perf_counter():
            return next(ticks)
    monkeypatch.setattr(loop, "time", Clock)
    rows = fit(**kw(tmp_path, Quadratic(), Recording(8, []), [1.0, 2.0], quiet=False))
    assert [r["seconds"] for r in rows] == [1.23, 2.5]
    assert "(1 s)" in capsys.readouterr().out


def test_torch_is_seeded_with_the_seed(tmp_path):
    model = Draws()
    fit(**kw(tmp_path, model, Recording(4, []), [1.0], seed=11))
    assert model.drawn == [float(torch.rand(1, generator=torch.Generator().manual_seed(11)))]


def test_a_cosine_schedule_of_two_epochs_trains_the_second_at_the_floor(tmp_path):
    rows = fit(**kw(tmp_path, Quadratic(), Recording(8, []), [1.0, 1.0], lr_schedule="cosine"))
    assert [r["lr"] for r in rows] == pytest.approx([0.1, loop.COSINE_FLOOR * 0.1])


def test_adam_leaves_a_parameter_no_step_touches(tmp_path):
    """b takes part in the first step only. With its gradient set to None afterwards, Adam
    skips it; a zeroed gradient would let the first step's momentum keep moving it."""

    class FirstOnly(Quadratic):
        def __init__(self):
            super().__init__()
            self.b = torch.nn.Parameter(torch.zeros(1))
            self.calls = 0

        def forward(self, idx):
            self.calls += 1
            loss = super().forward(idx)
            return loss + ((self.b - 1.0) ** 2).sum() if self.calls == 1 else loss
    model = FirstOnly()
    fit(**kw(tmp_path, model, Recording(12, []), [1.0]))  # 3 steps
    assert model.b.item() == pytest.approx(0.1, rel=1e-5)  # Adam's first step is lr, then none


def test_rank_one_of_two_trains_its_share_seeded_by_rank_and_leaves_the_rest_to_rank_zero(
        tmp_path, monkeypatch, capsys):
    wrapped, bars = [], []
    monkeypatch.setattr(loop, "dist_info", lambda: (1, 2))
    monkeypatch.setattr(loop, "progress", lambda **k: Bar(bars, **k))

    def ddp(module, **kwargs):
        wrapped.append((module, kwargs))
        return module
    monkeypatch.setattr(torch.nn.parallel, "DistributedDataParallel", ddp)
    model, log = Draws(), []
    fit(**kw(tmp_path, model, Recording(16, log), [1.0, 2.0, 3.0], seed=5, batch_size=2, patience=1))
    assert wrapped == [(model, {"find_unused_parameters": True})]
    perm = np.random.default_rng(5).permutation(16)
    assert log[:4] == [perm[1::2][i * 2:(i + 1) * 2].tolist() for i in range(4)]  # 8 of 16, 4 steps
    assert model.drawn[0] == float(torch.rand(1, generator=torch.Generator().manual_seed(6)))
    assert len(log) == 8 and [b.kwargs["disable"] for b in bars] == [1, 1]  # stopped after 2; no bar
    assert capsys.readouterr().out == ""  # nor the epoch lines, nor the early stop
    assert list(tmp_path.iterdir()) == []  # checkpoints and logs are rank 0's


def test_a_single_process_is_not_wrapped(tmp_path, monkeypatch):
    monkeypatch.setattr(torch.nn.parallel, "DistributedDataParallel",
                        lambda *a, **k: pytest.fail("wrapped a single process"))
    monkeypatch.setattr(loop, "dist_info", lambda: (0, 1))
    assert len(fit(**kw(tmp_path, Quadratic(), Recording(8, []), [1.0]))) == 1
