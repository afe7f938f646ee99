"""What `c2ftp replay`'s scene-size and budget figures MEAN (c2ftp/replay.py _by_size,
_budget_report): disjoint size bins with p50 / p99 (numpy linear) of their ticks; the budget
held when the ticks' p99 is at most the budget, a tick over it when its time EXCEEDS it, and
the steps' mean and shares over the objects predicted (steps >= 0). Skewed tick times so the
median, mean, p90, p99 and max differ; a tick exactly at the budget."""
from __future__ import annotations

import numpy as np
import pytest

from c2ftp.replay import _budget_report, _by_size


def test_size_bins_are_disjoint_with_p50_and_p99_of_their_ticks():
    """Ticks of 8 objects: 1, 2, 3, 4, 100 ms; of 9: 50 ms; of 64 and of 65: 7 and 9 ms."""
    ticks = [{"objects": 8, "ms": ms} for ms in (1.0, 2.0, 3.0, 4.0, 100.0)]
    ticks += [{"objects": 9, "ms": 50.0}, {"objects": 64, "ms": 7.0}, {"objects": 65, "ms": 9.0}]
    got = _by_size(ticks)
    assert list(got) == ["1-8", "9-16", "49-64", ">64"]
    assert got["1-8"] == {"ticks": 5, "p50": pytest.approx(3.0), "p99": pytest.approx(4 + 0.96 * 96)}
    assert got["9-16"] == {"ticks": 1, "p50": 50.0, "p99": 50.0}  # not cumulative: the 8-object ticks are not in it
    assert got["49-64"]["ticks"] == 1 and got[">64"]["ticks"] == 1 and got[">64"]["p50"] == 9.0
    assert 4 + 0.9 * 96 != pytest.approx(4 + 0.96 * 96) and np.mean([1.0, 2, 3, 4, 100]) != 3.0  # p90, mean


def test_budget_report_by_hand():
    """Budget 4 ms; ticks 1, 2, 3, 4 (exactly the budget: held), 100 ms; p99 96.16 > 4: not
    held. Steps (tau 10): (10, 10), (10, 0), (4, 9), (0, 0), (10,); 9 is not the full tau."""
    ms = [1.0, 2.0, 3.0, 4.0, 100.0]
    steps = [[10, 10], [10, 0], [4, 9], [0, 0], [10]]
    ticks = [{"ms": m, "steps": np.array(s), "tau": 10} for m, s in zip(ms, steps)]
    rep = _budget_report(ticks, 4.0)
    assert rep["budget_ms"] == 4.0 and rep["tau"] == 10
    assert rep["p99_ms"] == pytest.approx(4 + 0.96 * 96) and rep["held_p99"] is False
    assert rep["ticks_over"] == 1 and rep["share_over"] == pytest.approx(1 / 5)  # 4 ms is not over 4 ms
    # 9 objects' steps: 10 + 10 + 10 + 0 + 4 + 9 + 0 + 0 + 10 = 53
    assert rep["steps_mean"] == pytest.approx(53 / 9)
    assert rep["share_full_tau"] == pytest.approx(4 / 9) and rep["share_coarse_only"] == pytest.approx(3 / 9)
    # held: the p99 at most the budget (p99 96.16 <= 97 although the max, 100, is over it)
    held = _budget_report(ticks, 97.0)
    assert held["held_p99"] is True and held["ticks_over"] == 1
    at = _budget_report(ticks, 4 + 0.96 * 96)  # p99 exactly at the budget: held
    assert at["held_p99"] is True
    assert _budget_report(ticks, 100.0)["ticks_over"] == 0  # the 100 ms tick is at, not over
