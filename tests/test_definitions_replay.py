"""What `c2ftp replay`'s figures MEAN (c2ftp/replay.py): the accuracy of what was predicted
against where the vehicle was 0.2 .. 5 s later (minADE: min over K of the mean over the 25
steps; minFDE: min over K at 5 s; both averaged over the scored predictions, by status),
tick latency percentiles by scene size and memory as the median per minute, on stand-ins
whose every figure is known by hand."""
from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from c2ftp.data.tracks import TrackTable
from c2ftp.replay import _by_objects, _per_minute, replay


def two_vehicles():
    """Vehicles 1 and 2 recorded 0 .. 20 s at 10 Hz: straight at 10 m/s along y, at x = 0 and 3.5."""
    t = np.round(np.arange(0, 20.001, 0.1), 6)
    n = t.size
    return TrackTable(recording=np.array(["r"] * 2 * n), vehicle_id=np.r_[np.ones(n, int), np.full(n, 2)],
                      t_s=np.r_[t, t], x_m=np.r_[np.zeros(n), np.full(n, 3.5)], y_m=np.r_[10 * t, 10 * t],
                      lane=np.ones(2 * n, int))


class StandInScene:
    """Predicts, for each vehicle, two samples on its true future (x, 10 (t + 0.2 j)), j = 1..25:
    sample 0 offset 1 m in x at every step, sample 1 exact except 3 m off at the last step;
    vehicle 1 (status full) with the offsets x (1 + tick % 2), vehicle 2 (short) x 2."""
    made = []

    now = [0.0]  # the stand-in clock

    def __init__(self, predictor=None, **kw):
        self.t, self.ticks = None, 0
        self.predictor = SimpleNamespace(steps=3)  # the bundle's tau
        StandInScene.made.append(self)

    def __len__(self):
        return 2

    def update(self, t_s, ids, x, y, heading_rad=None, lane=None):
        self.t = t_s

    def predict(self, **kw):
        self.now[0] += (self.ticks + 1) ** 2 / 1e3  # tick k takes (k + 1)^2 ms
        fut_t = self.t + 0.2 * np.arange(1, 26)
        xy = np.zeros((2, 2, 25, 2))
        for i, (x0, scale) in enumerate(((0.0, 1 + self.ticks % 2), (3.5, 2))):
            xy[i, :, :, 0], xy[i, :, :, 1] = x0, 10 * fut_t
            xy[i, 0, :, 0] += 1.0 * scale
            xy[i, 1, -1, 0] += 3.0 * scale
        # the steps each object got: vehicle 1 the full tau, vehicle 2 1 step at even ticks and
        # none (coarse only) at odd ones; object 9 (too short: -1) no prediction
        steps = np.array([3, 1 - self.ticks % 2, -1])
        self.ticks += 1
        return SimpleNamespace(ids=np.array([1, 2, 9]), status=np.array(["full", "short", "too_short"]), steps=steps,
                               tracks=SimpleNamespace(vehicle_ids=np.array([1, 2]), status=np.array(["full", "short"]),
                                                      trajectories_xy=xy))


def test_replay_accuracy_5s_later_by_status_by_hand(monkeypatch):
    import c2ftp_runtime
    from c2ftp import replay as rp
    monkeypatch.setattr(c2ftp_runtime, "ScenePredictor", StandInScene)
    monkeypatch.setattr(rp, "time", SimpleNamespace(perf_counter=lambda: StandInScene.now[0]))
    rep = replay(two_vehicles(), None, rate_hz=10, cadence_hz=2, duration_s=None, show=False)
    # ticks every 0.5 s from 0 to 20 s: 41; scored where the record reaches 5 s on: 0 .. 15 s, 31
    assert rep["ticks"] == 41
    # tick k lasted (k + 1)^2 ms: p50 21^2; p99 at 0.99 x 40 = 39.6: 40^2 + 0.6 (41^2 - 40^2)
    assert rep["tick_ms"] == {"p50": pytest.approx(441.0), "p99": pytest.approx(1600 + 0.6 * 81), "max": pytest.approx(1681.0)}
    assert 37.0 ** 2 != pytest.approx(1600 + 0.6 * 81) and 41 * 42 * 83 / 6 / 41 != pytest.approx(441.0)  # p90, mean
    assert rep["tick_ms_by_objects"]["<=8"]["p50"] == pytest.approx(441.0)  # 3 objects each tick
    acc = rep["accuracy_5s"]
    assert acc["full"]["n"] == acc["short"]["n"] == 31
    # per prediction at offset scale c: sample 0 mean c, sample 1 mean 3c / 25 -> minADE 0.12 c;
    # minFDE min(c, 3c) = c. Vehicle 1: c = 1 at the 16 even ticks, 2 at the 15 odd ones
    assert acc["full"]["minADE"] == pytest.approx((16 * 0.12 + 15 * 0.24) / 31)
    assert acc["full"]["minFDE"] == pytest.approx((16 * 1.0 + 15 * 2.0) / 31)
    assert acc["short"]["minADE"] == pytest.approx(0.24) and acc["short"]["minFDE"] == pytest.approx(2.0)
    # the wrong definitions: per-step min (1 / 25 c), the last-but-one step (0 m), the mean
    # over the samples ((c + 3c / 25) / 2), the worst prediction (c = 2)
    for wrong in (0.04 * 2, 0.0, (2 + 0.24) / 2):
        assert wrong != pytest.approx(acc["short"]["minADE"]) or wrong != pytest.approx(acc["short"]["minFDE"])
    assert 0.24 != pytest.approx(acc["full"]["minADE"]) and 2.0 != pytest.approx(acc["full"]["minFDE"])
    assert rep["status_counts"] == {"full": 41, "short": 41, "too_short": 41}
    assert rep["budget"] is None


def test_replay_budget_figures_over_the_predicted_objects(monkeypatch):
    """The same 41 ticks of (k + 1)^2 ms against a 400 ms budget: over it (exceeding, not at:
    20^2 = 400 is not over) the ticks 21^2 .. 41^2, 21 of 41; p99 1648.6 > 400: not held.
    Steps over the 82 objects predicted (object 9's -1 left out): vehicle 1 tau = 3 at every
    tick, vehicle 2 1 step at the 21 even ticks, 0 at the 20 odd: mean (41 x 3 + 21) / 82."""
    import c2ftp_runtime
    from c2ftp import replay as rp
    monkeypatch.setattr(c2ftp_runtime, "ScenePredictor", StandInScene)
    monkeypatch.setattr(rp, "time", SimpleNamespace(perf_counter=lambda: StandInScene.now[0]))
    b = replay(two_vehicles(), None, rate_hz=10, cadence_hz=2, duration_s=None, show=False, budget_ms=400.0)["budget"]
    assert b["budget_ms"] == 400.0 and b["tau"] == 3
    assert b["ticks_over"] == 21 and b["share_over"] == pytest.approx(21 / 41)
    assert b["p99_ms"] == pytest.approx(1600 + 0.6 * 81) and b["held_p99"] is False
    assert b["steps_mean"] == pytest.approx((41 * 3 + 21 * 1) / 82)
    assert (41 * 3 + 21 * 1 - 41) / 123 != pytest.approx(b["steps_mean"])  # with the -1s
    assert b["share_full_tau"] == pytest.approx(41 / 82) and b["share_coarse_only"] == pytest.approx(20 / 82)


def test_tick_latency_by_scene_size_is_p50_and_p99_over_the_cumulative_bins():
    """Ticks of 4 objects (1, 2, 3, 4, 100 ms) and of 20 objects (50 ms): "<=8" holds the
    first five: p50 3, p99 4 + 0.96 x 96 (numpy linear), not p90 (61.6) nor the mean (22);
    "<=32" and above all six: p50 3.5 (between 3 and 4)."""
    ticks = [{"objects": 4, "ms": ms} for ms in (1.0, 2.0, 3.0, 4.0, 100.0)] + [{"objects": 20, "ms": 50.0}]
    b = _by_objects(ticks)
    assert b["<=8"] == {"ticks": 5, "p50": pytest.approx(3.0), "p99": pytest.approx(4 + 0.96 * 96)}
    assert b["<=32"]["ticks"] == 6 and b["<=32"]["p50"] == pytest.approx(3.5)
    assert b["<=32"]["p99"] == pytest.approx(50 + 0.95 * 50)  # 99 % of 5 intervals: 4.95 -> between 50 and 100
    assert set(b) == {"<=8", "<=16", "<=32", "<=48", "<=64"}  # no tick above 64: that bin left out
    # the bins' edges are inclusive: 8 objects are in "<=8", 64 in "<=64", 65 above
    edge = _by_objects([{"objects": 8, "ms": 5.0}, {"objects": 64, "ms": 7.0}, {"objects": 65, "ms": 9.0}])
    assert edge["<=8"] == {"ticks": 1, "p50": 5.0, "p99": 5.0}
    assert edge["<=64"]["ticks"] == 2 and edge[">64"]["ticks"] == 1
    assert 4 + 0.9 * 96 != pytest.approx(b["<=8"]["p99"]) and 22.0 != pytest.approx(b["<=8"]["p50"])


def test_memory_per_minute_is_the_median_from_the_first_ticks_time():
    """Minutes counted from the first tick (t0 = 30 s): 30 .. 89.9 s is minute 0 (1, 2, 9 MB:
    median 2, mean 4), 90 s starts minute 1 (5, 7 MB)."""
    ticks = [{"t_s": t, "rss_mb": r} for t, r in ((30.0, 1.0), (50.0, 9.0), (89.9, 2.0), (90.0, 5.0), (120.0, 7.0))]
    assert _per_minute(ticks) == [2.0, 6.0]
    assert np.mean([1.0, 9.0, 2.0]) != 2.0
