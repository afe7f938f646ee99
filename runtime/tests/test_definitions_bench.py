"""What `c2ftp-runtime bench`'s figures MEAN (c2ftp_runtime/cli.py bench): per tau and number
of targets, p50 and p90 of whole calls (ms) after three untimed ones, and per-target ms =
p50 / targets; on a stand-in predictor and clock whose timed calls last 1, 2, 3, 4 and 100 ms
(so p50, p90, p99 and the mean differ) and whose warm-ups last 1 s. Torch-free."""
from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from c2ftp_runtime import cli
from c2ftp_runtime.synthetic import scene_inputs

TIMED_MS = [1.0, 2.0, 3.0, 4.0, 100.0]


def test_bench_rows_p50_p90_and_per_target_by_hand(monkeypatch):
    from c2ftp_runtime import predictor as pred_mod
    now = [0.0]

    class Fake:
        def __init__(self, bundle, steps, threads, providers):
            self.tau = steps
            self.by_b = {}

        def predict(self, h, nb, m):
            b = h.shape[0]
            seq = self.by_b.setdefault(b, iter([1000.0] * 3 + [v * self.tau * b for v in TIMED_MS]))
            now[0] += next(seq) / 1e3
    monkeypatch.setattr(pred_mod, "Predictor", Fake)
    monkeypatch.setattr(cli, "time", SimpleNamespace(perf_counter=lambda: now[0]))
    rows = cli.bench("bundle", [1, 4], [1, 3], calls=5, inputs=scene_inputs(4))
    # call lengths x tau x targets; numpy's linear p50 of 1, 2, 3, 4, 100 is 3, p90 4 + 0.6 x 96
    want = {(tau, b): (3.0 * tau * b, (4 + 0.6 * 96) * tau * b) for tau in (1, 3) for b in (1, 4)}
    assert [(r["tau"], r["targets"]) for r in rows] == [(1, 1), (1, 4), (3, 1), (3, 4)]
    for r in rows:
        p50, p90 = want[(r["tau"], r["targets"])]
        assert r["p50_ms"] == pytest.approx(p50) and r["p90_ms"] == pytest.approx(p90)
        assert r["per_target_ms"] == pytest.approx(p50 / r["targets"])
        assert r["calls"] == 5 and r["threads"] == 1
    # the wrong definitions on these timings
    assert np.mean(TIMED_MS) != pytest.approx(3.0)                       # the mean for the median
    assert np.percentile(TIMED_MS, 99) != pytest.approx(4 + 0.6 * 96)    # p99 for p90
    assert (4 + 0.6 * 96) * 3 * 4 / 4 != pytest.approx(3.0 * 3 * 4 / 4)  # per target from p90
