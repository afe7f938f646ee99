"""Live input: resampling onto the grid (resample.py) and ScenePredictor, on the embedded real
NGSIM US-101 sample (10 Hz) with the jitter, rates and dropouts a tracker produces, and on
tracks whose answer is known by construction. Torch-free."""
from __future__ import annotations

import copy
from pathlib import Path

import numpy as np
import pytest

from c2ftp_runtime import DEFAULT_BUNDLE, InputError, Predictor, ResampleRule, ScenePredictor, resample_tracks

SAMPLE = Path(__file__).resolve().parents[2] / "c2ftp" / "assets" / "ngsim_us101_sample.csv"
T_NOW = 300.0


@pytest.fixture(scope="module")
def scene():
    """Every vehicle of the embedded sample seen in the 3.6 s up to T_NOW (10 Hz rows)."""
    if not SAMPLE.is_file():
        pytest.skip(f"{SAMPLE}: the embedded NGSIM sample lives in the repository beside runtime/")
    from c2ftp_runtime.io import read_tracks_csv
    t = read_tracks_csv(SAMPLE)
    sel = (t.t_s <= T_NOW + 1e-6) & (t.t_s > T_NOW - 3.6)
    return {k: getattr(t, k)[sel] for k in ("vehicle_id", "t_s", "x_m", "y_m", "lane")}


@pytest.fixture(scope="module")
def predictor():
    return Predictor(DEFAULT_BUNDLE, steps=3, seed=3)


def _at(s, times_by_vehicle):
    """Each vehicle's true position at the given times (linear between its 10 Hz rows)."""
    out = {k: [] for k in ("vehicle_id", "t_s", "x_m", "y_m", "lane")}
    for v, ts in times_by_vehicle.items():
        m = s["vehicle_id"] == v
        tv = s["t_s"][m]
        ts = ts[(ts >= tv[0]) & (ts <= tv[-1] + 1e-9)]
        out["vehicle_id"].append(np.full(ts.size, v))
        out["t_s"].append(ts)
        out["x_m"].append(np.interp(ts, tv, s["x_m"][m]))
        out["y_m"].append(np.interp(ts, tv, s["y_m"][m]))
        j = np.clip(np.searchsorted(tv, ts), 0, tv.size - 1)
        out["lane"].append(s["lane"][m][j])
    return {k: np.concatenate(v) for k, v in out.items()}


def _feed(sp, rows):
    """One update per distinct time, as a tracker publishes object lists."""
    for t in np.unique(rows["t_s"]):
        m = rows["t_s"] == t
        sp.update(float(t), rows["vehicle_id"][m], rows["x_m"][m], rows["y_m"][m], lane=rows["lane"][m])


def test_on_grid_rows_pass_unchanged(scene):
    r = resample_tracks(scene["vehicle_id"], scene["t_s"], scene["x_m"], scene["y_m"], scene["lane"])
    full = np.isin(r.vehicle_id, r.present_ids[r.status == "full"])
    assert full.any()
    for v in np.unique(r.vehicle_id[full])[:20]:
        m = r.vehicle_id == v
        for t, x, y in zip(r.t_s[m], r.x_m[m], r.y_m[m]):
            k = np.flatnonzero((scene["vehicle_id"] == v) & (np.abs(scene["t_s"] - t) < 1e-6))
            assert k.size == 1 and scene["x_m"][k[0]] == x and scene["y_m"][k[0]] == y


@pytest.mark.parametrize("rate_hz,jitter_s", [(10, 0.010), (25, 0.002)])
def test_jittered_tracker_input_predicts_like_the_exact_grid(scene, predictor, rate_hz, jitter_s):
    exact = predictor.predict_tracks(scene["vehicle_id"], scene["t_s"], scene["x_m"], scene["y_m"], scene["lane"])
    full = exact.vehicle_ids[exact.status == "full"]
    assert full.size >= 10
    rng = np.random.default_rng(rate_hz)
    nominal = T_NOW - np.arange(0, 3.55, 1.0 / rate_hz)[::-1]
    times = {v: np.sort(nominal + rng.uniform(-jitter_s, jitter_s, nominal.size)) for v in np.unique(scene["vehicle_id"])}
    for ts in times.values():
        ts[-1] = T_NOW  # the query time is the latest list's
    rows = _at(scene, times)
    sp = ScenePredictor(predictor=predictor)
    _feed(sp, rows)
    out = sp.predict(seed=3)
    assert set(full) <= set(out.tracks.vehicle_ids[out.tracks.status == "full"])
    err_mean, err_samples = [], []
    for v in full:
        i = int(np.flatnonzero(exact.vehicle_ids == v)[0])
        j = int(np.flatnonzero(out.tracks.vehicle_ids == v)[0])
        a, b = exact.prediction, out.tracks.prediction
        err_mean.append(np.linalg.norm(exact.to_caller(a.coarse_mean)[i, -1] - out.tracks.to_caller(b.coarse_mean)[j, -1]))
        if np.array_equal(exact.vehicle_ids, out.tracks.vehicle_ids):  # the same noise per target
            err_samples.append(np.linalg.norm(exact.trajectories_xy[i, :, -1] - out.tracks.trajectories_xy[j, :, -1],
                                              axis=-1).mean())
    assert np.mean(err_mean) < 0.05, np.mean(err_mean)
    if err_samples:
        assert np.mean(err_samples) < 0.05, np.mean(err_samples)


def test_dropouts_leave_no_object_silently_missing(scene, predictor):
    rng = np.random.default_rng(7)
    rows = dict(scene)
    keep = np.ones(rows["t_s"].size, bool)
    for v in np.unique(rows["vehicle_id"]):  # a dropout of 1-3 frames in most tracks, never at the end
        m = np.flatnonzero(rows["vehicle_id"] == v)
        if m.size > 8:
            a = rng.integers(1, m.size - 5)
            keep[m[a:a + rng.integers(1, 4)]] = False
    rows = {k: v[keep] for k, v in rows.items()}
    sp = ScenePredictor(predictor=predictor)
    _feed(sp, rows)
    out = sp.predict()
    now = np.unique(rows["vehicle_id"][np.abs(rows["t_s"] - T_NOW) < 1e-6])
    assert set(now) <= set(out.ids.tolist())  # every object in the latest list is reported
    for v in out.ids:
        st = out.of(v)
        assert st["status"] in ("full", "short", "too_short")
        assert ("trajectories_xy" in st) == (st["status"] != "too_short")
    exact = predictor.predict_tracks(scene["vehicle_id"], scene["t_s"], scene["x_m"], scene["y_m"], scene["lane"])
    # a 0.3 s dropout is bridged: whoever had 3 s of history still has
    assert set(exact.vehicle_ids[exact.status == "full"]) <= set(out.ids[out.status == "full"])


def _straight(sp, ids, t0, t1, rate_hz=10, speed=(0.0, 20.0), x0=None):
    for t in np.arange(t0, t1 + 1e-9, 1.0 / rate_hz):
        xs = np.array([3.7 * i if x0 is None else x0[i] for i in range(len(ids))], float)
        sp.update(float(t), np.array(ids), xs + speed[0] * t, speed[1] * t + 10.0 * np.arange(len(ids)))


def test_short_history_is_predicted_with_a_constant_velocity_fill():
    rule = ResampleRule(min_history_s=0.4)
    t = np.arange(0.0, 1.01, 0.1)  # 1 s of a straight 20 m/s track
    r = resample_tracks(np.zeros(t.size, int), t, np.zeros(t.size), 20.0 * t, t_now=1.0, rule=rule)
    assert r.status.tolist() == ["short"] and r.history_s[0] == pytest.approx(1.0)
    assert np.allclose(r.y_m, 20.0 * (1.0 - 0.2 * np.arange(15, -1, -1)))  # the fill continues the line back
    r = resample_tracks(np.zeros(3, int), np.array([0.8, 0.9, 1.0]), np.zeros(3), np.zeros(3), t_now=1.0, rule=rule)
    assert r.status.tolist() == ["too_short"] and r.vehicle_id.size == 0
    sp = ScenePredictor(DEFAULT_BUNDLE, steps=3)
    _straight(sp, [1, 2, 3], 0.0, 4.0)
    _straight(sp, [1, 2, 3, 4], 4.1, 5.0, x0=[3.7, 7.4, 11.1, 3.7 * 2 + 0.2])
    out = sp.predict()
    assert dict(zip(out.ids.tolist(), out.status.tolist())) == {1: "full", 2: "full", 3: "full", 4: "short"}
    assert out.of(4)["trajectories_xy"].shape == (20, 25, 2)


def test_bad_lists_are_refused_and_leave_the_state_unchanged():
    sp = ScenePredictor(DEFAULT_BUNDLE, steps=3)
    _straight(sp, [1, 2, 3, 4], 0.0, 3.2)
    state = copy.deepcopy(sp._tracks), sp.last_update_s
    ids = np.array([1, 2, 3, 4])
    good_x, good_y = 3.7 * np.arange(4), 20.0 * 3.3 + 10.0 * np.arange(4)
    bad = [
        ("not finite", dict(t_s=3.3, ids=ids, x_m=np.r_[good_x[:3], np.nan], y_m=good_y)),
        ("goes back", dict(t_s=3.0, ids=ids, x_m=good_x, y_m=good_y)),
        ("more than once", dict(t_s=3.3, ids=np.array([1, 2, 2, 4]), x_m=good_x, y_m=good_y)),
        ("feet", dict(t_s=3.3, ids=ids, x_m=good_x / 0.3048, y_m=good_y / 0.3048)),
        ("shape", dict(t_s=3.3, ids=ids, x_m=good_x[:3], y_m=good_y)),
        ("finite time", dict(t_s=float("nan"), ids=ids, x_m=good_x, y_m=good_y)),
        (r"heading_rad\[2\] = inf is not finite", dict(t_s=3.3, ids=ids, x_m=good_x, y_m=good_y,
                                                        heading_rad=np.array([0.0, np.nan, np.inf, 1.0]))),
    ]
    for why, kw in bad:
        with pytest.raises(InputError, match=why):
            sp.update(**kw)
        assert (sp._tracks, sp.last_update_s) == state, why
    sp.update(3.3, ids, good_x, good_y)  # and it goes on as before
    assert sp.predict().status.tolist() == ["full"] * 4


def test_an_id_switch_starts_a_new_track_and_is_reported():
    sp = ScenePredictor(DEFAULT_BUNDLE, steps=3)
    _straight(sp, [1, 2, 3, 4], 0.0, 3.2)
    x = 3.7 * np.arange(4)
    y = 20.0 * 3.3 + 10.0 * np.arange(4)
    y[2] += 100.0  # object 3 jumps 100 m in 0.1 s
    sp.update(3.3, np.array([1, 2, 3, 4]), x, y)
    out = sp.predict()
    assert [e["id"] for e in out.events] == [3] and "id switch" in out.events[0]["event"]
    assert dict(zip(out.ids.tolist(), out.status.tolist()))[3] == "too_short"
    assert sp.predict().events == []  # reported once


def test_memory_is_bounded_and_gone_objects_are_forgotten():
    sp = ScenePredictor(DEFAULT_BUNDLE, steps=3, forget_after_s=1.0)
    _straight(sp, [1, 2], 0.0, 60.0)
    longest = max(len(tr.t) for tr in sp._tracks.values())
    assert longest <= sp.window_s * 10 + 3
    _straight(sp, [2], 60.1, 61.5)
    assert sorted(sp._tracks) == [2]


def _tracks(spans, rate_hz=10.0, speed=20.0, gap=None):
    """Straight 20 m/s tracks on parallel lanes, vehicle i seen over spans[i] = (t0, t1) s;
    ``gap`` = (vehicle, t_from, t_to): that vehicle's rows in (t_from, t_to) dropped."""
    rows = []
    for v, (t0, t1) in enumerate(spans):
        for t in np.arange(t0, t1 + 1e-9, 1.0 / rate_hz):
            if gap and gap[0] == v and gap[1] < t < gap[2]:
                continue
            rows.append((v, t, 3.7 * v, speed * t + 10.0 * v))
    v, t, x, y = (np.array(c) for c in zip(*rows))
    return v.astype(np.int64), t, x, y


def test_predict_tracks_limits_statuses_and_seed(predictor):
    """predict_tracks' own arguments, by construction: vehicle 0 has 4 s of history (full), 1
    has 1.0 s (short), 2 has 0.2 s (too short); min_history_s=1.5 turns 1 too short;
    max_gap_s=0.3 refuses to bridge vehicle 0's 0.45 s dropout (then it is 1.5 s: short);
    a heading per row sets each target's forward axis; t_now after the latest row is
    refused with that row's time; the seed is passed through."""
    v, t, x, y = _tracks([(0.0, 4.0), (3.0, 4.0), (3.8, 4.0)])
    out = predictor.predict_tracks(v, t, x, y, seed=5)
    assert out.vehicle_ids.tolist() == [0, 1] and out.status.tolist() == ["full", "short"]
    assert out.too_short_ids.tolist() == [2] and out.t_now == pytest.approx(4.0)
    assert out.history_s.tolist() == pytest.approx([3.0, 1.0])
    again = predictor.predict_tracks(v, t, x, y, seed=5)
    other = predictor.predict_tracks(v, t, x, y, seed=6)
    np.testing.assert_array_equal(out.prediction.trajectories, again.prediction.trajectories)
    assert not np.array_equal(out.prediction.trajectories, other.prediction.trajectories)
    strict = predictor.predict_tracks(v, t, x, y, seed=5, min_history_s=1.5)
    assert strict.vehicle_ids.tolist() == [0] and strict.too_short_ids.tolist() == [1, 2]
    v, t, x, y = _tracks([(0.0, 4.0), (0.0, 4.0)], gap=(0, 2.3, 2.6))
    assert predictor.predict_tracks(v, t, x, y).status.tolist() == ["full", "full"]
    assert predictor.predict_tracks(v, t, x, y, max_gap_s=0.3).status.tolist() == ["short", "full"]
    v, t, x, y = _tracks([(0.0, 4.0)])
    h = np.full(t.size, np.pi / 2 + 0.05)  # the map's lane direction, 0.05 rad off the motion
    fwd = predictor.predict_tracks(v, t, x, y, heading_rad=h).forward_xy[0]
    assert fwd == pytest.approx([np.cos(np.pi / 2 + 0.05), np.sin(np.pi / 2 + 0.05)], abs=1e-6)
    with pytest.raises(InputError, match=r"t_now=4\.5; expected a finite time at or before the latest row \(4\.000 s\)"):
        predictor.predict_tracks(v, t, x, y, t_now=4.5)
