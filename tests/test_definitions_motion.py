"""What the motion classes MEAN at their thresholds (c2ftp/metrics/motion.py): standing is a
last-second speed BELOW 0.5 m/s and a future within (below) 1 m; the speed is the last
second's displacement (hist[-1] - hist[-6]) over 1 s. Exact floating-point inputs at each
threshold, so that < vs <= and the window's length are pinned."""
from __future__ import annotations

import numpy as np

from c2ftp.metrics.motion import STANDING, STRAIGHT, motion_classes

T = 25


def window(last_second_m, reach_m, earlier_m=0.0):
    """History along +y ending at the origin: the last second (5 steps) covers last_second_m,
    the second before it earlier_m more; the future creeps along +y to reach_m at 5 s."""
    y = np.zeros(16)
    y[-6:] = np.linspace(-last_second_m, 0.0, 6)
    y[:-6] = -last_second_m - earlier_m * np.linspace(1.0, 0.1, 10)
    hist = np.stack([np.zeros(16), y], -1)[None]
    fut = np.stack([np.zeros(T), np.linspace(reach_m / T, reach_m, T)], -1)[None]
    return hist, fut


def test_standing_speed_and_reach_are_strict_thresholds():
    assert motion_classes(*window(0.25, 0.5)).tolist() == [STANDING]
    # 0.5 m in the last second is 0.5 m/s: not below 0.5 m/s
    assert motion_classes(*window(0.5, 0.5)).tolist() == [STRAIGHT]
    assert motion_classes(*window(0.4375, 0.5)).tolist() == [STANDING]
    # the future reaching exactly 1 m: not within (below) 1 m
    assert motion_classes(*window(0.25, 1.0)).tolist() == [STRAIGHT]
    assert motion_classes(*window(0.25, 0.9375)).tolist() == [STANDING]


def test_standing_speed_is_over_the_last_second_only():
    """0.25 m in the last second after 3 m the second before: standing (a 2 s window would
    see 1.625 m/s)."""
    assert motion_classes(*window(0.25, 0.5, earlier_m=3.0)).tolist() == [STANDING]
    # and the other way round: 0.75 m in the last second after standing
    assert motion_classes(*window(0.75, 0.5, earlier_m=0.0)).tolist() == [STRAIGHT]


def test_standing_reach_is_the_farthest_the_future_goes():
    """A slow car that creeps 1.5 m ahead and back to 0.5 m by 5 s: its future went more than
    1 m away: not standing (the 5 s position alone would say standing)."""
    hist, fut = window(0.25, 0.5)
    fut = fut.copy()
    fut[0, :, 1] = np.r_[np.linspace(0.1, 1.5, 12), np.linspace(1.4, 0.5, 13)]
    assert motion_classes(hist, fut).tolist() == [STRAIGHT]
    assert np.linalg.norm(fut[0, -1]) < 1.0 < np.linalg.norm(fut, axis=-1).max()


def test_mean_group_metrics_over_three_seeds_is_the_mean_with_each_runs_5s_values():
    """Three runs whose turning minADE / minFDE are (1..5) x 1, 2, 6 (mean x 3, median x 2)
    and miss rates 0.1, 0.2, 0.6; standing empty (None) in every run."""
    from c2ftp.metrics.motion import mean_group_metrics
    h = np.array([1.0, 2, 3, 4, 5])
    runs = [{"turning": {"n": 4, "minADE": (h * m / 2).tolist(), "minFDE": (h * m).tolist(), "miss_rate_2m": mr},
             "standing": None} for m, mr in ((1.0, 0.1), (2.0, 0.2), (6.0, 0.6))]
    got = mean_group_metrics(runs)
    assert got["standing"] is None
    t = got["turning"]
    assert t["n"] == 4
    np.testing.assert_allclose(t["minFDE"], h * (1 + 2 + 6) / 3)
    np.testing.assert_allclose(t["minADE"], h * (1 + 2 + 6) / 3 / 2)
    assert abs(t["miss_rate_2m"] - (0.1 + 0.2 + 0.6) / 3) < 1e-12 and abs(t["miss_rate_2m"] - 0.2) > 0.05
    assert t["minFDE_5s_per_run"] == [5.0, 10.0, 30.0] and t["miss_rate_2m_per_run"] == [0.1, 0.2, 0.6]
    assert "minFDE_5s_per_run" not in mean_group_metrics(runs[:1])["turning"]  # one run: no per-run lists
