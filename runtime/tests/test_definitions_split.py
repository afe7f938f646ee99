"""What `c2ftp-runtime bench`'s split_ms MEANS (c2ftp_runtime/cli.py split_of, bench): per
part, the graph's CPU ms over the parts run at once, numpy = the wall time less the graphs'
(never below 0), each the MEDIAN over the timed calls. Torch-free."""
from __future__ import annotations

from types import SimpleNamespace

import pytest

from c2ftp_runtime import cli
from c2ftp_runtime.synthetic import scene_inputs


def test_split_of_one_call_by_hand():
    t = {"wall_ms": 20.0, "coarse_cpu_ms": 8.0, "context_cpu_ms": 4.0, "estimator_cpu_ms": 12.0, "parts": 2.0}
    assert cli.split_of(t) == {"coarse": 4.0, "context": 2.0, "estimator": 6.0, "numpy": 20.0 - (4 + 2 + 6)}
    one = dict(t, parts=1.0)  # one part: the CPU ms are wall ms; 24 ms > 20: numpy 0, not -4
    assert cli.split_of(one) == {"coarse": 8.0, "context": 4.0, "estimator": 12.0, "numpy": 0.0}


def test_bench_split_is_the_median_over_the_timed_calls(monkeypatch):
    """Five timed calls whose coarse graph took 1, 2, 3, 4, 100 ms (one part; context and
    estimator 1 ms each), wall 200 ms: coarse the median 3 (the mean would be 22); numpy the
    median of 200 - c - 2 over the calls, 195 (each part's median on its own)."""
    from c2ftp_runtime import predictor as pred_mod
    now = [0.0]
    coarse = iter([0.5] * 3 + [1.0, 2.0, 3.0, 4.0, 100.0])

    class Fake:
        def __init__(self, bundle, steps, threads, providers):
            pass

        def predict(self, h, nb, m):
            now[0] += 0.2
            c = next(coarse)
            return SimpleNamespace(timing={"wall_ms": 200.0, "coarse_cpu_ms": c, "context_cpu_ms": 1.0,
                                           "estimator_cpu_ms": 1.0, "parts": 1.0})
    monkeypatch.setattr(pred_mod, "Predictor", Fake)
    monkeypatch.setattr(cli, "time", SimpleNamespace(perf_counter=lambda: now[0]))
    (row,) = cli.bench("b", [1], [3], calls=5, inputs=scene_inputs(1))
    assert row["split_ms"] == {"coarse": pytest.approx(3.0), "context": 1.0, "estimator": 1.0,
                               "numpy": pytest.approx(200.0 - 3.0 - 2.0)}
    assert row["p50_ms"] == pytest.approx(200.0)
