"""Building samples from track tables known by construction: lane labels of vehicles that
start at different times, the map heading reaching the target frames, progress per
recording, and the loaders' refusals."""
from __future__ import annotations

import numpy as np
import pytest

from c2ftp.data.samples import LAT_KEEP, SampleSet, build_samples, split_masks
from c2ftp.data.tracks import DataFormatError, TrackTable

from .test_batches import sample_set


def straight(vid, lane, step0, steps, x, v=15.0, dt=0.2, heading=None):
    t = dt * np.arange(step0, step0 + steps)
    return dict(vehicle_id=np.full(steps, vid), t_s=t, x_m=np.full(steps, x), y_m=v * t, lane=np.full(steps, lane),
                heading_rad=None if heading is None else np.full(steps, heading))


def table(rows, recording="r"):
    cols = {k: np.concatenate([r[k] for r in rows]) for k in ("vehicle_id", "t_s", "x_m", "y_m", "lane")}
    hs = [r["heading_rad"] for r in rows]
    return TrackTable(recording=np.full(cols["t_s"].shape[0], recording), heading_rad=None if hs[0] is None else np.concatenate(hs),
                      **cols)


def test_vehicles_that_keep_their_lanes_are_all_labelled_keep_whenever_they_start():
    """Three vehicles in lanes 1, 2, 3 whose tracks start at steps 0, 10 and 5: the lane
    window around each anchor stops at the vehicle's own first and last steps."""
    t = table([straight(1, 1, 0, 60, 1.8), straight(2, 2, 10, 60, 5.5), straight(3, 3, 5, 60, 9.2)])
    s = build_samples(t)
    assert len(s) == 3 * (60 - 40)  # 41-step windows (16 history incl. the present + 25 future) and set(s.vehicle_id.tolist()) == {1, 2, 3}
    assert (s.lat == LAT_KEEP).all(), np.unique(s.lat, return_counts=True)


def test_a_map_heading_sets_the_target_frame():
    """A vehicle driving north whose lane heads 30 degrees east of north: in the target frame
    (y along the heading) its future runs 30 degrees to the left of y; without a heading the
    frame follows the motion and the future runs along y."""
    h = np.pi / 2 - np.radians(30)
    with_h = build_samples(table([straight(1, 1, 0, 41, 0.0, heading=h)]))
    without = build_samples(table([straight(1, 1, 0, 41, 0.0)]))
    f = with_h.fut[0, -1]
    assert np.degrees(np.arctan2(-f[0], f[1])) == pytest.approx(30.0, abs=0.1)  # to the left: x < 0
    assert without.fut[0, -1, 0] == pytest.approx(0.0, abs=1e-4) and without.fut[0, -1, 1] == pytest.approx(75.0, abs=1e-3)


def test_progress_counts_one_per_recording():
    rows = [table([straight(1, 1, 0, 41, 0.0)], recording=r) for r in ("a", "b", "c")]
    t = TrackTable.concat(rows)
    calls = []
    s = build_samples(t, progress=calls.append)
    assert calls == [1, 1, 1] and s.recording.tolist() == ["a", "b", "c"]


def test_split_by_an_unknown_key_is_refused_naming_it():
    with pytest.raises(ValueError, match=r"split by 'scene'; expected 'vehicle' or 'recording'"):
        split_masks(sample_set(4), by="scene")


def test_a_split_file_with_a_pickled_array_is_refused(tmp_path):
    arrays = sample_set(3).arrays()
    arrays["recording"] = np.array([{"a": 1}] * 3, dtype=object)  # an object array: pickled
    np.savez(tmp_path / "x.npz", **arrays)
    with pytest.raises(DataFormatError, match=r"x\.npz: .*pickled"):
        SampleSet.load(tmp_path / "x.npz")


def accel(vid, v0, v1, steps=60, heading_x=False, x0=0.0, lane=1):
    """Along +y (or +x) at v0 m/s for the first 16 steps, then speed v1: 5 Hz."""
    v = np.where(np.arange(steps) < 16, v0, v1).astype(float)
    s = np.concatenate([[0.0], np.cumsum(v[1:] * 0.2)])
    t = 0.2 * np.arange(steps)
    x, y = (s, np.full(steps, x0)) if heading_x else (np.full(steps, x0), s)
    return dict(vehicle_id=np.full(steps, vid), t_s=t, x_m=x, y_m=y, lane=np.full(steps, lane), heading_rad=None)


@pytest.mark.parametrize("heading_x", [False, True])
def test_braking_is_a_future_speed_below_80_percent_of_the_history_speed(heading_x):
    """From the anchor at step 15: 15 -> 10 m/s (67 %) brakes, 15 -> 13 m/s (87 %) does not,
    a slow 0.8 -> 0.4 m/s brakes too; driving east or north alike (x0 off the axis)."""
    from c2ftp.data.samples import LON_BRAKING, LON_NORMAL
    for v1, want in ((10.0, LON_BRAKING), (13.0, LON_NORMAL)):
        s = build_samples(table([accel(1, 15.0, v1, heading_x=heading_x, x0=3.0)]))
        assert s.lon[0] == want and s.lon.dtype == np.int64 and s.fut.dtype == np.float32
    s = build_samples(table([accel(1, 0.8, 0.4, heading_x=heading_x, x0=3.0)]))
    assert s.lon[0] == LON_BRAKING


def test_a_lane_change_at_the_tracks_first_step_is_seen_from_the_first_anchors():
    """Lane 1 at step 0 only, lane 2 after: the anchors up to step 20 look back to step 0
    (the track's first) and see a change to the right; later ones keep."""
    from c2ftp.data.samples import LAT_RIGHT
    r = straight(1, 2, 0, 60, 1.8)
    r["lane"] = r["lane"].copy()
    r["lane"][0] = 1
    s = build_samples(table([r]))
    anchors = np.round(s.t_s / 0.2).astype(int)
    assert s.lat[anchors <= 20].tolist() == [LAT_RIGHT] * 6 and (s.lat[anchors > 20] == LAT_KEEP).all()


def test_a_lane_change_four_seconds_ahead_counts_whichever_vehicle_ends_first():
    """Vehicle 1 ends at step 40, vehicle 2 runs to 99 and changes to lane 3 at step 60: its
    anchor at step 40 sees the change 20 steps (4 s) ahead (whatever another track does at
    that step); 39 does not."""
    from c2ftp.data.samples import LAT_RIGHT
    v2 = straight(2, 2, 0, 100, 5.5)
    v2["lane"] = np.where(np.arange(100) >= 60, 3, 2)
    s = build_samples(table([straight(1, 1, 0, 41, 1.8), v2]))
    m = s.vehicle_id == 2
    lat = dict(zip(np.round(s.t_s[m] / 0.2).astype(int).tolist(), s.lat[m].tolist()))
    assert lat[39] == LAT_KEEP and lat[40] == LAT_RIGHT


def test_the_feature_spec_reaches_the_neighbour_grid():
    """A neighbour 30 m ahead is beyond the default grid's 27.4 m and inside one of 6 m cells."""
    from c2ftp_runtime.featurize import FeatureSpec
    rows = [straight(1, 1, 0, 41, 1.8), straight(2, 1, 0, 41, 1.8)]
    rows[1]["y_m"] = rows[1]["y_m"] + 30.0
    t = table(rows)
    assert not build_samples(t).nbrs_mask[0].any()
    assert build_samples(t, FeatureSpec(cell_m=6.0)).nbrs_mask[0].any()
