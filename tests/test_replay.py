"""`c2ftp replay` on the embedded real NGSIM sample: a tracker's lists with jitter and
dropouts drive a ScenePredictor; the report counts every tick, scores the predictions
against the recording 5 s later, and the GIF is written."""
from __future__ import annotations

import json

import pytest


def test_replay_of_the_embedded_sample(tmp_path):
    from c2ftp import assets
    from c2ftp.replay import replay
    from c2ftp_runtime import Predictor, default_bundle
    t = assets.sample_tracks()
    p = Predictor(default_bundle(), steps=3, threads=1)
    rep = replay(t, p, rate_hz=10, jitter_ms=5, dropout=0.05, cadence_hz=2, duration_s=8.0, seed=1,
                 video=tmp_path / "r.gif", show=False)
    assert rep["ticks"] >= 10 and rep["tick_ms"]["p50"] > 0
    assert sum(rep["status_counts"].values()) >= rep["ticks"]  # every present object has a status
    full = rep["accuracy_5s"]["full"]
    assert full["n"] > 0 and 0 < full["minADE"] < 3.0 and full["minADE"] <= full["minFDE"] + 1e-9
    assert (tmp_path / "r.gif").stat().st_size > 10_000
    bins = rep["tick_ms_by_objects"]  # cumulative: a bin holds every tick of the smaller ones
    counts = [bins[k]["ticks"] for k in bins if k.startswith("<=")]
    assert counts == sorted(counts) and max(counts) <= rep["ticks"]
    assert sum(v["ticks"] for k, v in bins.items() if k.startswith(">")) + max(counts) == rep["ticks"]
    assert len(rep["rss_mb"]["median_per_minute"]) == 1  # 8 s of recording: one minute
    json.dumps(rep)  # the report is plain JSON


def test_replay_refuses_bad_rates():
    from c2ftp import assets
    from c2ftp.data.tracks import DataFormatError
    from c2ftp.replay import replay
    from c2ftp_runtime import Predictor, default_bundle
    p = Predictor(default_bundle(), steps=3, threads=1)
    with pytest.raises(DataFormatError, match="cadence_hz"):
        replay(assets.sample_tracks(), p, rate_hz=5, cadence_hz=10, show=False)
    with pytest.raises(DataFormatError, match="recording"):
        replay(assets.sample_tracks(), p, recording="nope", show=False)


def test_lane_bounds_of_a_real_commonroad_scene_frame_its_vehicles():
    """The replay's map: every lanelet's two bounds of the named scene, and the scene's
    vehicles lie between the outermost bounds (the same coordinates)."""
    import numpy as np

    from c2ftp.data.commonroad import lane_bounds, read_commonroad
    from tests.conftest import COMMONROAD_DIR, need
    f = sorted(need(COMMONROAD_DIR).glob("*.xml"))[0]
    t = read_commonroad(f)
    rec = str(t.recording[0])
    bounds = lane_bounds([COMMONROAD_DIR], rec)
    assert len(bounds) >= 4 and len(bounds) % 2 == 0 and all(b.shape[1] == 2 for b in bounds)
    pts = np.concatenate(bounds)
    inside = ((t.x_m >= pts[:, 0].min() - 1) & (t.x_m <= pts[:, 0].max() + 1)
              & (t.y_m >= pts[:, 1].min() - 1) & (t.y_m <= pts[:, 1].max() + 1))
    assert inside.mean() > 0.99
    assert lane_bounds([COMMONROAD_DIR], "no such scene") == []


def test_replay_with_lane_paths_on_a_real_mona_scene():
    """The densest MONA-East scene, 5 s at 10 Hz, with the scene's lanelets as every object's
    lane paths: some predictions follow them (the report counts and scores them apart), the
    others are exactly the replay without lanes (same seed), and over all of them the 5 s
    endpoint error is no worse."""
    import numpy as np

    from c2ftp.data.commonroad import lane_map
    from c2ftp.data.prepare import read_tracks
    from c2ftp.replay import replay
    from c2ftp_runtime import Predictor, default_bundle
    from tests.conftest import SHARED, need
    f = need(SHARED / "data" / "mona" / "east") / "C-DEU_MONAEast-2_1200_T-1279.xml"
    tracks = read_tracks("commonroad", [f], show_progress=False)
    p = Predictor(default_bundle(), steps=1, threads=1)
    kw = dict(rate_hz=10.0, duration_s=5.0, seed=0, show=False)
    plain = replay(tracks, p, **kw)
    lanes = replay(tracks, p, lanes=lambda rec: lane_map([f], rec), **kw)
    assert plain["ticks"] == lanes["ticks"] and "lane_paths" not in plain
    n = lanes["lane_paths"]["n"]
    assert 0 < n < lanes["accuracy_5s"]["full"]["n"] + lanes["accuracy_5s"]["short"]["n"]
    for s in ("full", "short"):
        a, b = plain["accuracy_5s"][s], lanes["accuracy_5s"][s]
        assert a["n"] == b["n"] and b["minFDE"] <= a["minFDE"] + 1e-9
    assert np.isfinite(lanes["lane_paths"]["minFDE"])
