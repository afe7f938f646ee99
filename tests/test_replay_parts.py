"""The pieces of `c2ftp replay` on inputs known by construction: the tracker's object lists
(times, who is present, interpolated positions, lanes, jitter, dropout), the latency bins by
scene size, memory per minute, and the refusals."""
from __future__ import annotations

import numpy as np
import pytest

from c2ftp.data.tracks import DataFormatError, TrackTable
from c2ftp.replay import _by_objects, _lists, _per_minute, replay


def tracks(heading=False):
    """Vehicle 1 on 0..2 s, vehicle 2 on 1..3 s, rows every 0.1 s, y = 10 t, lanes 1 / 2, and
    vehicle 2 changing to lane 3 at 2 s."""
    t1, t2 = np.round(np.arange(0, 2.01, 0.1), 6), np.round(np.arange(1.0, 3.01, 0.1), 6)
    lane2 = np.where(t2 < 2.0 - 1e-9, 2, 3)
    return TrackTable(recording=np.array(["r"] * (t1.size + t2.size)), vehicle_id=np.r_[np.ones(t1.size, int), np.full(t2.size, 2)],
                      t_s=np.r_[t1, t2], x_m=np.r_[np.zeros(t1.size), np.full(t2.size, 3.5)], y_m=np.r_[10 * t1, 10 * t2],
                      lane=np.r_[np.ones(t1.size, int), lane2],
                      heading_rad=np.r_[np.full(t1.size, 1.5), np.full(t2.size, 1.6)] if heading else None)


def test_object_lists_at_the_nominal_rate_without_jitter_or_dropout():
    lists = list(_lists(tracks(), 2.0, 0.0, 0.0, None, np.random.default_rng(0)))
    times = [ts for ts, *_ in lists]
    assert times == pytest.approx([0.0, 0.5, 1.0, 1.5, 2.0, 2.5, 3.0])
    assert [ids.tolist() for _, ids, *_ in lists] == [[1], [1], [1, 2], [1, 2], [1, 2], [2], [2]]
    ts, ids, x, y, lane, head = lists[3]  # t = 1.5
    assert x.tolist() == [0.0, 3.5] and y == pytest.approx([15.0, 15.0]) and lane.tolist() == [1, 2]
    assert ids.dtype == np.int64 and lane.dtype == np.int64 and np.isnan(head).all()
    assert lists[4][4].tolist() == [1, 3]  # at 2.0 s: the row at the list's time
    assert lists[5][4].tolist() == [3]


def test_object_lists_between_rows_interpolate_and_carry_headings():
    ts, ids, x, y, lane, head = next(iter(_lists(tracks(heading=True), 4.0, 0.0, 0.0, None, np.random.default_rng(0))))
    lists = list(_lists(tracks(heading=True), 4.0, 0.0, 0.0, None, np.random.default_rng(0)))
    ts, ids, x, y, lane, head = lists[5]  # t = 1.25 s, between the rows of 1.2 and 1.3 s
    assert ts == pytest.approx(1.25) and y == pytest.approx([12.5, 12.5]) and head.tolist() == [1.5, 1.6]
    assert len(lists) == 13


def test_object_lists_stop_at_the_duration_and_jitter_keeps_time_increasing():
    assert len(list(_lists(tracks(), 2.0, 0.0, 0.0, 1.0, np.random.default_rng(0)))) == 3  # 0, 0.5, 1.0 s
    times = [ts for ts, *_ in _lists(tracks(), 10.0, 0.08, 0.0, None, np.random.default_rng(1))]
    assert len(times) == 31 and np.all(np.diff(times) > 0) and min(times) >= 0.0 and max(times) <= 3.0
    nominal = np.arange(31) / 10.0
    off = np.array(times) - nominal
    assert np.abs(off[1:-1]).max() <= 0.08 + 1e-9 and np.abs(off[1:-1]).max() > 0.04  # jitter is there


def test_dropout_leaves_out_about_its_share_of_objects():
    full = sum(ids.size for _, ids, *_ in _lists(tracks(), 10.0, 0.0, 0.0, None, np.random.default_rng(2)))
    kept = sum(ids.size for _, ids, *_ in _lists(tracks(), 10.0, 0.0, 0.3, None, np.random.default_rng(2)))
    assert full == 42 and 0.55 * full < kept < 0.85 * full


def test_latency_bins_are_cumulative_by_scene_size():
    ticks = [{"objects": n, "ms": ms} for n, ms in ((5, 1.0), (16, 2.0), (40, 3.0), (70, 4.0))]
    b = _by_objects(ticks)
    assert list(b) == ["<=8", "<=16", "<=32", "<=48", "<=64", ">64"]
    assert [b[k]["ticks"] for k in b] == [1, 2, 2, 3, 3, 1]  # 16 objects: in "<=16"
    assert b["<=16"]["p50"] == 1.5 and b["<=48"]["p50"] == 2.0 and b[">64"]["p99"] == 4.0
    assert b["<=48"]["p99"] == pytest.approx(np.percentile([1.0, 2.0, 3.0], 99))
    assert "<=8" not in _by_objects([{"objects": 9, "ms": 1.0}])  # empty bins are left out
    edge = _by_objects([{"objects": 64, "ms": 1.0}, {"objects": 50, "ms": 2.0}, {"objects": 65, "ms": 3.0}])
    assert edge["<=64"]["ticks"] == 2 and edge[">64"] == {"ticks": 1, "p50": 3.0, "p99": 3.0}


def test_memory_is_the_median_of_each_minute_of_recording_time():
    ticks = [{"t_s": t, "rss_mb": r} for t, r in ((100.0, 1.0), (130.0, 2.0), (160.5, 3.0), (225.0, 4.0))]
    assert _per_minute(ticks) == [1.5, 3.0, 4.0]


@pytest.mark.parametrize("kw,match", [
    ({"rate_hz": 0}, r"rate_hz=0, cadence_hz=10.0; expected 0 < cadence_hz <= rate_hz"),
    ({"cadence_hz": 0}, r"rate_hz=10.0, cadence_hz=0; expected"),
    ({"rate_hz": 5, "cadence_hz": 10}, r"rate_hz=5, cadence_hz=10; expected"),
    ({"dropout": 1.0}, r"dropout=1.0, jitter_ms=0.0; expected 0 <= dropout < 1, jitter >= 0"),
    ({"dropout": -0.1}, r"dropout=-0.1"),
    ({"jitter_ms": -1}, r"jitter_ms=-1; expected"),
    ({"recording": "x"}, r"recording 'x' not in the input; found \['r'\]"),
])
def test_replay_refuses_bad_settings_naming_them(kw, match):
    with pytest.raises(DataFormatError, match=match):
        replay(tracks(), None, show=False, **kw)


def test_replay_report_counts_ticks_objects_and_statuses():
    """The default bundle on the two vehicles (and a second, smaller recording at the same
    time, first by name, that the default choice passes over): one tick per list at cadence = rate, every second list at half;
    a status per object per tick; nothing scored, for no track reaches 5 s further."""
    t = tracks()
    other = TrackTable(recording=np.array(["a"] * 3), vehicle_id=np.array([9, 9, 9]), t_s=np.array([1.0, 1.1, 1.2]),
                       x_m=np.zeros(3), y_m=np.array([0.0, 1.0, 2.0]), lane=np.ones(3, int))
    both = TrackTable.concat([t, other])
    rep = replay(both, None, rate_hz=10, cadence_hz=10, dropout=0.0, jitter_ms=0.0, show=False)
    assert rep["recording"] == "r" and rep["ticks"] == 31
    assert rep["objects_per_tick"]["max"] == 2
    assert sum(rep["status_counts"].values()) == round(rep["objects_per_tick"]["mean"] * rep["ticks"])
    assert rep["status_counts"]["full"] == 0  # 3 s of recording: no full 3 s history before its end
    assert rep["accuracy_5s"] == {"full": {"n": 0}, "short": {"n": 0}}
    assert rep["tick_ms"]["p50"] <= rep["tick_ms"]["p99"] <= rep["tick_ms"]["max"]
    assert rep["rss_mb"]["max"] >= rep["rss_mb"]["end"] > 0
    assert replay(both, None, rate_hz=10, cadence_hz=5, show=False)["ticks"] == 16


def test_no_tick_before_the_first_object_is_seen():
    """With 95 % of the detections missed, the first lists are empty: the predictor has no
    object yet, and those lists make no tick."""
    t = tracks()
    rng = np.random.default_rng(4)
    lists = list(_lists(t, 10.0, 0.0, 0.95, None, rng))
    first = next(i for i, (_, ids, *_) in enumerate(lists) if ids.size)
    assert first > 0
    rep = replay(t, None, rate_hz=10, cadence_hz=10, dropout=0.95, seed=4, duration_s=None, show=False)
    assert rep["ticks"] == len(lists) - first


def test_video_draws_the_vehicles_and_their_samples_per_frame(tmp_path, monkeypatch):
    """Two frames on the two-vehicle scene: the GIF is written atomically; each drawn frame
    puts the objects at their positions and one line per predicted sample, titled with the
    time and counts; the map's polylines are drawn when given, else the tracks."""
    import matplotlib.pyplot as plt

    from c2ftp import replay as rp
    t = tracks()
    traj = np.zeros((2, 3, 25, 2), np.float32)
    traj[1, :, :, 0] = 3.5
    frames = [(1.0, np.array([1, 2]), np.array([0.0, 3.5]), np.array([10.0, 10.0]), np.array([1, 2]), traj),
              (1.5, np.array([1]), np.array([0.0]), np.array([15.0]), np.array([1]), traj[:1])]
    drawn = []
    real_close = plt.close

    def spy(fig):
        ax = fig.axes[0]
        drawn.append((ax.get_title(), len(ax.get_lines()), ax.collections[-1].get_offsets().tolist(),
                      ax.get_xlim(), ax.get_xlabel(), ax.get_aspect(), ax.get_ylim(), ax.get_ylabel()))
        real_close(fig)
    monkeypatch.setattr(plt, "close", spy)
    road = [np.array([[-2.0, 0.0], [-2.0, 40.0]]), np.array([[6.0, 0.0], [6.0, 40.0]])]
    rp.write_video(tmp_path / "v.gif", t, frames, road=road)
    title, n_lines, dots, xlim, xlabel, aspect, ylim, ylabel = drawn[0]
    assert ylim == (np.min(t.y_m) - 5, np.max(t.y_m) + 5) and ylabel == "y (m)"
    assert title == "r  t = 1.5 s  (1 objects, 1 predicted)"  # the last frame drawn
    assert n_lines == 2 + 3 and dots == [[0.0, 15.0]]  # the two bounds + one line per sample
    assert xlim == (np.min(t.x_m) - 5, np.max(t.x_m) + 5) and xlabel == "x (m)" and aspect == 1.0
    data = (tmp_path / "v.gif").read_bytes()
    assert data[:6] in (b"GIF87a", b"GIF89a") and [p.name for p in tmp_path.iterdir()] == ["v.gif"]
    from PIL import Image
    with Image.open(tmp_path / "v.gif") as gif:
        assert gif.n_frames == 2 and gif.info["duration"] == 100  # 10 frames per second
    drawn.clear()
    f0, f1 = frames
    rp.write_video(tmp_path / "w.gif", t, [f0, f0, f0, f1, f0, f0], max_frames=2)  # no map: the tracks
    title, n_lines, *_ = drawn[0]
    assert n_lines == 3 and title.startswith("r  t = 1.5 s")  # every third frame (0 and 3) of 6


def test_replay_scores_the_predictions_whose_track_reaches_5_s_further(tmp_path):
    """Two vehicles straight at 15 m/s for 12 s, lists at 10 Hz, predictions at 2 Hz (25 ticks
    at 0, 0.5 .. 12 s): at 0 s each has one row (too short), before 3 s a short history, from
    3 s on a full one; a prediction is scored when its track runs 5 s past the tick (ticks up
    to 7 s: 9 full and 5 short ticks per vehicle). A straight road is easy: well under a metre."""
    t = np.round(np.arange(0, 12.001, 0.1), 6)
    n = t.size
    tt = TrackTable(recording=np.array(["r"] * 2 * n), vehicle_id=np.r_[np.ones(n, int), np.full(n, 2)],
                    t_s=np.r_[t, t], x_m=np.r_[np.zeros(n), np.full(n, 3.7)], y_m=np.r_[15 * t, 15 * t + 20],
                    lane=np.r_[np.ones(n, int), np.full(n, 2)])
    rep = replay(tt, None, rate_hz=10, cadence_hz=2, duration_s=None, show=False, video=tmp_path / "v.gif")
    assert rep["ticks"] == 25 and rep["objects_per_tick"] == {"mean": 2.0, "max": 2}
    assert rep["status_counts"] == {"full": 2 * 19, "short": 2 * 5, "too_short": 2}
    acc = rep["accuracy_5s"]
    assert acc["full"]["n"] == 2 * 9 and acc["short"]["n"] == 2 * 5
    for s in ("full", "short"):
        assert 0 < acc[s]["minADE"] < acc[s]["minFDE"] < 1.0
    assert rep["video"] == str(tmp_path / "v.gif") and (tmp_path / "v.gif").stat().st_size > 1000
    assert rep["tick_ms_by_objects"]["<=8"]["ticks"] == 25
    assert replay(tt, None, rate_hz=10, cadence_hz=2, duration_s=5.0, show=False)["ticks"] == 11  # 0 .. 5 s


def test_slow_rates_are_accepted():
    """1 Hz lists, a prediction every other list: 0..3 s gives 4 lists and 2 ticks."""
    rep = replay(tracks(), None, rate_hz=1.0, cadence_hz=0.5, duration_s=None, show=False)
    assert rep["ticks"] == 2 and rep["rate_hz"] == 1.0 and rep["cadence_hz"] == 0.5


def test_replay_report_units_threads_map_and_progress(tmp_path, capsys):
    """Tick times in milliseconds, memory in MB from the first tick to the last, the
    predictor's threads, the map callable asked for the replayed recording, the progress bar
    on by default, and at most 10 recording names in a refusal."""
    from c2ftp_runtime import Predictor, default_bundle
    p = Predictor(default_bundle(), steps=3, threads=1)
    asked = []
    rep = replay(tracks(), p, rate_hz=10, cadence_hz=10, video=tmp_path / "v.gif",
                 road=lambda rec: asked.append(rec) or [np.array([[0.0, 0.0], [0.0, 30.0]])])
    assert asked == ["r"] and rep["threads"] == 1
    assert 0.05 < rep["tick_ms"]["p50"] <= rep["tick_ms"]["p99"] <= rep["tick_ms"]["max"] < 10_000
    assert 0 < rep["rss_mb"]["start"] and 0 < rep["rss_mb"]["end"] <= rep["rss_mb"]["max"]
    assert "replay r" in capsys.readouterr().err  # the progress bar, shown by default
    many = TrackTable.concat([TrackTable(recording=np.array([f"r{i:02d}"]), vehicle_id=np.array([i]), t_s=np.array([0.0]),
                                         x_m=np.zeros(1), y_m=np.zeros(1), lane=np.ones(1, int)) for i in range(12)])
    with pytest.raises(DataFormatError, match=r"found \['r00', .*'r09'\]$"):
        replay(many, p, recording="x", show=False)


def spy_scene(monkeypatch):
    """Replace the ScenePredictor replay builds by one that records what replay hands it: every
    update's arguments and every prediction with the time it was asked at -> the list of the
    scene predictors made."""
    import c2ftp_runtime
    real = c2ftp_runtime.ScenePredictor
    made = []

    class Spy(real):
        def __init__(self, *a, **kw):
            super().__init__(*a, **kw)
            self.updates, self.outs = [], []
            made.append(self)

        def update(self, t_s, ids, x_m, y_m, heading_rad=None, lane=None):
            self.updates.append((t_s, np.array(ids), heading_rad, lane))
            super().update(t_s, ids, x_m, y_m, heading_rad=heading_rad, lane=lane)

        def predict(self, *a, **kw):
            out = super().predict(*a, **kw)
            self.outs.append((self.updates[-1][0], out))
            return out
    monkeypatch.setattr(c2ftp_runtime, "ScenePredictor", Spy)
    return made


def test_replay_hands_the_lanes_and_headings_to_the_scene_predictor(monkeypatch):
    """Headings go to the ScenePredictor when the list has one (NaN: none), lanes when any is
    a lane id (>= 0; lane 0 is one); the predictor given is the one used."""
    from c2ftp_runtime import Predictor, default_bundle
    made = spy_scene(monkeypatch)
    p = Predictor(default_bundle(), steps=3, threads=1)
    replay(tracks(heading=True), p, rate_hz=2, cadence_hz=2, show=False)
    sp = made[-1]
    assert sp.predictor is p
    t, ids, head, lane = sp.updates[3]  # t = 1.5 s: both vehicles
    assert ids.tolist() == [1, 2] and head.tolist() == [1.5, 1.6] and lane.tolist() == [1, 2]
    replay(tracks(), p, rate_hz=2, cadence_hz=2, show=False)  # no headings recorded
    assert all(h is None for _, _, h, _ in made[-1].updates)
    tt = tracks(heading=True)
    tt.heading_rad[tt.vehicle_id == 1] = np.nan  # vehicle 1 without, vehicle 2 with a heading
    tt.lane[:] = 0
    replay(tt, p, rate_hz=2, cadence_hz=2, show=False)
    ups = made[-1].updates
    assert ups[0][2] is None and ups[3][2][1] == 1.6 and np.isnan(ups[3][2][0])  # 0 s: vehicle 1 alone
    assert all(ln.tolist() == [0] * ids.size for _, ids, _, ln in ups)
    tt.lane[:] = -1  # no lane known
    replay(tt, p, rate_hz=2, cadence_hz=2, show=False)
    assert all(ln is None for *_, ln in made[-1].updates)


def test_replay_scores_each_prediction_against_the_recorded_track(monkeypatch):
    """minADE / minFDE of the K samples against the track interpolated at the 25 future steps,
    averaged by status over the predictions whose track lasts 5 s past the tick: vehicle 1
    ends at 9.3 s (ticks 0.5 .. 4 s scored), vehicle 2 at 12.3 s (0.5 .. 7 s); the truth here is
    known in closed form (straight at 15 m/s)."""
    made = spy_scene(monkeypatch)
    t1, t2 = np.round(np.arange(0, 9.301, 0.1), 6), np.round(np.arange(0, 12.301, 0.1), 6)
    tt = TrackTable(recording=np.array(["r"] * (t1.size + t2.size)), vehicle_id=np.r_[np.ones(t1.size, int), np.full(t2.size, 2)],
                    t_s=np.r_[t1, t2], x_m=np.r_[np.zeros(t1.size), np.full(t2.size, 3.7)], y_m=np.r_[15 * t1, 15 * t2 + 20],
                    lane=np.r_[np.ones(t1.size, int), np.full(t2.size, 2)])
    rep = replay(tt, None, rate_hz=10, cadence_hz=2, duration_s=None, show=False)
    want = {"full": [], "short": []}
    for ts, out in made[-1].outs:
        if out.tracks is None:
            continue
        for i, v in enumerate(out.tracks.vehicle_ids):
            end, x0, y0 = (9.3, 0.0, 0.0) if v == 1 else (12.3, 3.7, 20.0)
            if ts + 5.0 > end + 1e-9:
                continue
            fut = ts + 0.2 * np.arange(1, 26)
            err = np.hypot(out.tracks.trajectories_xy[i, ..., 0] - x0, out.tracks.trajectories_xy[i, ..., 1] - (15 * fut + y0))
            want[str(out.tracks.status[i])].append((err.mean(1).min(), err[:, -1].min()))
    assert len(want["full"]) + len(want["short"]) == 8 + 14  # from 0.5 s (at 0 s a single row: too short)
    for s, e in want.items():
        got = rep["accuracy_5s"][s]
        assert got["n"] == len(e)
        assert got["minADE"] == pytest.approx(np.mean([a for a, _ in e]), rel=1e-6)
        assert got["minFDE"] == pytest.approx(np.mean([b for _, b in e]), rel=1e-6)


def test_replay_times_and_memory_per_tick(monkeypatch):
    """A clock whose k-th tick takes k + 1 ms and a memory reading that changes per tick: the
    report's percentiles, maximum, first / last / largest memory are those of the ticks."""
    from types import SimpleNamespace

    from c2ftp import replay as rp
    calls = []

    def clock():  # called at a list's start and, on a tick, at its end
        calls.append(None)
        n = len(calls)
        return n * 10.0 if n % 2 else (n - 1) * 10.0 + (n // 2) * 1e-3
    monkeypatch.setattr(rp, "time", SimpleNamespace(perf_counter=clock))
    mem = iter([100.0] + [200.0 + (7 * k) % 11 for k in range(31)])
    monkeypatch.setattr("c2ftp.benchmark.resident_mb", lambda: next(mem))
    rep = replay(tracks(), None, rate_hz=10, cadence_hz=10, show=False)
    assert rep["ticks"] == 31
    assert rep["tick_ms"] == pytest.approx({"p50": 16.0, "p99": 30.7, "max": 31.0})
    tick_mem = [200.0 + (7 * k) % 11 for k in range(31)]
    assert rep["rss_mb"]["start"] == 100.0 and rep["rss_mb"]["end"] == tick_mem[-1] == 201.0
    assert rep["rss_mb"]["max"] == 210.0


def test_replay_at_a_later_clock_time_the_progress_bar_and_the_list_times(monkeypatch, capsys):
    """A recording that starts at 25 s: the lists are the same, 25 s later; the progress bar
    counts the lists (31 of 31, none shown when show=False); the list times replay hands on
    are _lists' with the jitter in seconds and the seed's draws."""
    t = tracks()
    late = TrackTable(**{**t.__dict__, "t_s": t.t_s + 25.0})
    a = list(_lists(t, 2.0, 0.0, 0.0, None, np.random.default_rng(0)))
    b = list(_lists(late, 2.0, 0.0, 0.0, None, np.random.default_rng(0)))
    assert [x[0] + 25.0 for x in a] == pytest.approx([x[0] for x in b]) and len(a) == len(b) == 7
    assert [x[1].tolist() for x in a] == [x[1].tolist() for x in b]
    made = spy_scene(monkeypatch)
    replay(late, None, rate_hz=10, cadence_hz=10, show=True)
    assert "31/31" in capsys.readouterr().err
    replay(late, None, rate_hz=10, cadence_hz=10, show=False)
    assert capsys.readouterr().err == ""
    replay(late, None, rate_hz=10, cadence_hz=10, jitter_ms=40.0, seed=3, show=False)
    want = [x[0] for x in _lists(late, 10.0, 0.04, 0.0, 60.0, np.random.default_rng(3))]
    assert [u[0] for u in made[-1].updates] == pytest.approx(want, rel=1e-12, abs=0)


def test_jitter_and_dropout_draws():
    """Jitter: list k at t0 + k / rate + the k-th uniform draw in [-jitter, jitter] (kept
    increasing and within the recording); dropout: one uniform draw per object present, and
    none drawn without jitter or dropout."""
    t = tracks()
    lists = list(_lists(t, 2.0, 0.1, 0.0, None, np.random.default_rng(5)))
    u = np.random.default_rng(5).uniform(-0.1, 0.1, 7)
    want = np.clip(np.arange(7) / 2.0 + u, 0.0, 3.0)
    assert [x[0] for x in lists] == pytest.approx(np.maximum.accumulate(want), abs=1e-6)
    rng = np.random.default_rng(6)
    kept = [x[1].tolist() for x in _lists(t, 2.0, 0.0, 0.5, None, rng)]
    ref = np.random.default_rng(6)
    present = [[1], [1], [1, 2], [1, 2], [1, 2], [2], [2]]
    assert kept == [[v for v in ids if not ref.random() < 0.5] for ids in present]


def test_lists_edge_cases():
    """An empty list keeps integer ids and lanes; a vehicle's last row gives its lane."""
    lists = list(_lists(tracks(), 10.0, 0.0, 0.95, None, np.random.default_rng(4)))
    empty = next(x for x in lists if x[1].size == 0)
    assert empty[1].dtype == np.int64 and empty[4].dtype == np.int64
    one = TrackTable(recording=np.array(["r"] * 3), vehicle_id=np.ones(3, int), t_s=np.array([0.0, 0.5, 1.0]),
                     x_m=np.zeros(3), y_m=np.array([0.0, 5.0, 10.0]), lane=np.array([1, 1, 2]))
    assert [x[4].tolist() for x in _lists(one, 2.0, 0.0, 0.0, None, np.random.default_rng(0))] == [[1], [1], [2]]
    assert _per_minute([{"t_s": t, "rss_mb": r} for t, r in ((10.0, 1.0), (65.0, 2.0), (71.0, 3.0))]) == [1.5, 3.0]


def test_replay_defaults_and_what_is_not_written(tmp_path):
    """60 s of recording by default; seed 0 by default; no prediction tick is an error naming
    the recording; a video with no predicted frame is not written."""
    t = np.arange(0, 70.01, 1.0)
    tt = TrackTable(recording=np.array(["r"] * t.size), vehicle_id=np.ones(t.size, int), t_s=t,
                    x_m=np.zeros(t.size), y_m=15 * t, lane=np.ones(t.size, int))
    assert replay(tt, None, rate_hz=1, cadence_hz=1, show=False)["ticks"] == 61
    two = tracks()
    a = replay(two, None, dropout=0.5, show=False)
    assert a["status_counts"] == replay(two, None, dropout=0.5, seed=0, show=False)["status_counts"]
    assert a["status_counts"] != replay(two, None, dropout=0.5, seed=1, show=False)["status_counts"]
    with pytest.raises(DataFormatError, match=r"recording 'r': no prediction tick"):
        replay(two, None, dropout=0.9999, show=False)
    single = TrackTable(recording=np.array(["r"]), vehicle_id=np.array([1]), t_s=np.array([0.0]),
                        x_m=np.zeros(1), y_m=np.zeros(1), lane=np.ones(1, int))
    rep = replay(single, None, video=tmp_path / "v.gif", show=False)
    assert rep["ticks"] == 1 and "video" not in rep and not (tmp_path / "v.gif").exists()


def test_video_keeps_at_most_150_frames_by_default(tmp_path, monkeypatch):
    """300 frames: every second one is animated (the animation is stopped before drawing)."""
    import matplotlib.animation

    from c2ftp import replay as rp

    class Stop(Exception):
        pass

    def stub(fig, draw, frames, **kw):
        got.append(frames)
        raise Stop
    got = []
    monkeypatch.setattr(matplotlib.animation, "FuncAnimation", stub)
    f = (0.0, np.array([1]), np.zeros(1), np.zeros(1), np.array([1]), np.zeros((1, 1, 25, 2), np.float32))
    with pytest.raises(Stop):
        rp.write_video(tmp_path / "v.gif", tracks(), [f] * 300)
    assert got == [150] and not (tmp_path / "v.gif").exists()


def test_video_lines_are_the_samples_in_their_targets_colours_over_the_map(tmp_path, monkeypatch):
    """One frame of two targets x two samples with distinct x and y: each sample is drawn as
    its x against its y, in its target's colour (C0, C1), above the grey map polylines and
    under the vehicles' dots; without a map the recording's points stand for the road."""
    import matplotlib.colors as mcolors
    import matplotlib.pyplot as plt

    from c2ftp import replay as rp
    t = tracks()
    traj = np.zeros((2, 2, 25, 2), np.float32)
    for j in range(2):
        for k in range(2):
            traj[j, k, :, 0] = 3.5 * j + 0.1 * k
            traj[j, k, :, 1] = 10.0 + np.arange(25) * (1.0 + k)
    frame = (1.0, np.array([1, 2]), np.array([0.0, 3.5]), np.array([10.0, 10.0]), np.array([1, 2]), traj)
    seen = []
    real_close = plt.close

    def spy(fig):
        ax = fig.axes[0]
        seen.append(([(ln.get_xdata().tolist(), ln.get_ydata().tolist(), mcolors.to_hex(ln.get_color()),
                       ln.get_zorder()) for ln in ax.get_lines()],
                     [(c.get_offsets().tolist(), c.get_zorder()) for c in ax.collections]))
        real_close(fig)
    monkeypatch.setattr(plt, "close", spy)
    road = [np.array([[-2.0, 0.0], [-2.0, 40.0]]), np.array([[6.0, 0.0], [6.5, 40.0]])]
    rp.write_video(tmp_path / "v.gif", t, [frame], road=road)
    (lines, colls), = seen
    assert [ln[:2] for ln in lines[:2]] == [([-2.0, -2.0], [0.0, 40.0]), ([6.0, 6.5], [0.0, 40.0])]
    assert {ln[2] for ln in lines[:2]} == {mcolors.to_hex("0.6")}
    cycle = [mcolors.to_hex(f"C{j}") for j in range(2)]
    assert [ln[2] for ln in lines[2:]] == [cycle[0], cycle[0], cycle[1], cycle[1]]
    for (x, y, _, _), (j, k) in zip(lines[2:], [(0, 0), (0, 1), (1, 0), (1, 1)]):
        assert x == pytest.approx(traj[j, k, :, 0].tolist()) and y == pytest.approx(traj[j, k, :, 1].tolist())
    road_z, sample_z = {ln[3] for ln in lines[:2]}, {ln[3] for ln in lines[2:]}
    assert colls == [([[0.0, 10.0], [3.5, 10.0]], 3)] and max(road_z) < min(sample_z) and max(sample_z) < 3
    seen.clear()
    rp.write_video(tmp_path / "w.gif", t, [frame])
    _, colls = seen[0]
    assert colls[0][0] == np.c_[t.x_m, t.y_m].tolist() and colls[0][1] < colls[1][1]
