"""`c2ftp replay --budget-ms`: the report says whether the ticks held the budget and which
steps the objects got; tick latency by disjoint scene-size bins."""
from __future__ import annotations

import numpy as np
import pytest

from c2ftp.data.tracks import TrackTable
from c2ftp.replay import _budget_report, _by_size, replay


def scene(n=6, t1=5.0):
    """n vehicles side by side, 4 m apart, at 10 m/s along y, rows every 0.1 s."""
    t = np.round(np.arange(0, t1 + 1e-9, 0.1), 6)
    return TrackTable(recording=np.array(["r"] * (n * t.size)), vehicle_id=np.repeat(np.arange(1, n + 1), t.size),
                      t_s=np.tile(t, n), x_m=np.repeat(4.0 * np.arange(n), t.size), y_m=np.tile(10 * t, n),
                      lane=np.ones(n * t.size, int))


def test_sizes_are_disjoint_bins():
    ticks = [{"objects": n, "ms": ms} for n, ms in ((3, 1.0), (8, 2.0), (9, 5.0), (40, 9.0), (70, 20.0))]
    got = _by_size(ticks)
    assert list(got) == ["1-8", "9-16", "33-48", ">64"]
    assert got["1-8"]["ticks"] == 2 and got["1-8"]["p50"] == pytest.approx(1.5) and got[">64"]["p99"] == 20.0


def test_budget_report_counts_the_ticks_over_and_the_steps():
    ticks = [{"ms": ms, "steps": np.array(st), "tau": 10} for ms, st in ((5.0, [10, 10]), (12.0, [10, 0]), (8.0, [4]))]
    rep = _budget_report(ticks, 10.0)
    assert rep["ticks_over"] == 1 and rep["share_over"] == pytest.approx(1 / 3) and rep["tau"] == 10
    assert rep["steps_mean"] == pytest.approx(34 / 5) and rep["share_full_tau"] == pytest.approx(3 / 5)
    assert rep["share_coarse_only"] == pytest.approx(1 / 5) and rep["held_p99"] is False


def test_replay_with_a_budget_reports_it_and_degrades_the_far_objects():
    rep = replay(scene(), None, rate_hz=10, cadence_hz=5, duration_s=None, show=False, budget_ms=0.01, ego_id=1,
                 near_m=5.0)
    b = rep["budget"]
    assert b["budget_ms"] == 0.01 and b["held_p99"] is False and b["ticks_over"] == rep["ticks"]
    assert b["tau"] == 5 and 0 < b["share_coarse_only"] < 1 and 0 < b["share_full_tau"] < 1  # the bundle's tau; ego + 1 neighbour full
    assert "1-8" in rep["tick_ms_by_size"]
    assert replay(scene(), None, rate_hz=10, cadence_hz=5, duration_s=None, show=False)["budget"] is None
