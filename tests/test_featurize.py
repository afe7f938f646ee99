"""Featurizer and sample builder on hand-built track tables with known answers."""
from __future__ import annotations

import numpy as np
import pytest

from c2ftp.data.samples import LAT_KEEP, LAT_LEFT, LAT_RIGHT, LON_BRAKING, LON_NORMAL, build_recording, split_masks
from c2ftp_runtime.featurize import DEFAULT_SPEC, featurize_scene

DT = 0.1


def straight(vid, lane, y0, speed, t0=0.0, t1=10.0, x=None):
    t = np.arange(round(t0 / DT), round(t1 / DT) + 1) * DT
    return {"vehicle_id": np.full(t.size, vid), "t_s": t,
            "x_m": np.full(t.size, (lane - 0.5) * 3.66 if x is None else x),
            "y_m": y0 + speed * (t - t0), "lane": np.full(t.size, lane)}


def table(*vehicles):
    return {k: np.concatenate([v[k] for v in vehicles]) for k in vehicles[0]}


def build(tab):
    return build_recording("r", tab["vehicle_id"], tab["t_s"], tab["x_m"], tab["y_m"], tab["lane"])


def at(s, vid, t):
    i = np.flatnonzero((s.vehicle_id == vid) & np.isclose(s.t_s, t))
    assert i.size == 1, (vid, t, i)
    return int(i[0])


def test_neighbour_20m_ahead_left_lane_lands_in_expected_cell():
    s = build(table(straight(1, 3, 0.0, 10.0), straight(2, 2, 20.0, 10.0)))
    i = at(s, 1, 4.0)
    row = int(np.floor((20.0 + 27.432) / 4.572 + 0.5))  # 10
    cell = 0 * 13 + row  # left column
    assert np.flatnonzero(s.nbrs_mask[i]).tolist() == [cell]
    assert np.allclose(s.nbrs[i, cell, -1], [-3.66, 20.0], atol=1e-4)
    assert np.allclose(s.nbrs[i, cell, 0], [-3.66, 20.0 - 30.0], atol=1e-4)  # 3 s earlier, target frame
    # and the left neighbour sees the target in its right column, 20 m behind
    j = at(s, 2, 4.0)
    assert np.flatnonzero(s.nbrs_mask[j]).tolist() == [2 * 13 + int(np.floor((-20 + 27.432) / 4.572 + 0.5))]


def test_hist_and_fut_relative_to_position_at_t():
    s = build(table(straight(1, 2, 5.0, 8.0)))
    i = at(s, 1, 3.0)
    assert np.allclose(s.hist[i, :, 1], 8.0 * (np.arange(16) * 0.2 - 3.0), atol=1e-4)
    assert np.allclose(s.fut[i, :, 1], 8.0 * np.arange(1, 26) * 0.2, atol=1e-4)
    assert s.hist.shape[1:] == (16, 2) and s.fut.shape[1:] == (25, 2) and s.nbrs.shape[1:] == (39, 16, 2)


def test_target_cell_stays_empty_and_far_or_two_lanes_away_is_absent():
    s = build(table(straight(1, 3, 0.0, 10.0), straight(2, 3, 1.0, 10.0),  # own cell
                    straight(3, 1, 0.0, 10.0), straight(4, 3, 40.0, 10.0)))  # 2 lanes left, 40 m
    i = at(s, 1, 4.0)
    assert not s.nbrs_mask[i].any()
    assert DEFAULT_SPEC.target_cell == 19


def test_neighbour_without_full_history_is_absent():
    s = build(table(straight(1, 2, 0.0, 10.0), straight(2, 2, 20.0 + 10.0 * 2.0, 10.0, t0=2.0)))
    # at t = 4 s, vehicle 2 has only 2 s of history: absent; at t = 5 s it has 3 s: present
    assert not s.nbrs_mask[at(s, 1, 4.0)].any()
    assert s.nbrs_mask[at(s, 1, 5.0)].sum() == 1


def test_lane_change_3s_ahead_gives_right_label_and_left_after():
    v = straight(1, 2, 0.0, 10.0, t0=-2.0, t1=17.0)
    v["lane"] = np.where(v["t_s"] >= 7.0 - 1e-9, 3, 2)  # moves one lane right at 7 s
    s = build(table(v))
    assert s.lat[at(s, 1, 4.0)] == LAT_RIGHT  # the change is 3 s ahead
    assert s.lat[at(s, 1, 3.0)] == LAT_RIGHT  # exactly 4 s ahead still counts
    assert s.lat[at(s, 1, 2.8)] == LAT_KEEP  # 4.2 s ahead: outside the horizon
    assert s.lat[at(s, 1, 9.0)] == LAT_RIGHT  # 2 s after: the lane 4 s ago differs
    assert s.lat[at(s, 1, 11.2)] == LAT_KEEP  # 4.2 s after: outside again
    w = straight(1, 3, 0.0, 10.0, t1=14.0)
    w["lane"] = np.where(w["t_s"] >= 7.0 - 1e-9, 2, 3)  # one lane left
    s2 = build(table(w))
    assert s2.lat[at(s2, 1, 4.0)] == LAT_LEFT
    assert s2.lat[at(s2, 1, 9.0)] == LAT_LEFT


def _braking_case(v_fut):
    t = np.arange(0, 81) * DT  # 8 s
    y = np.where(t <= 3.0, 10.0 * t, 30.0 + v_fut * (t - 3.0))
    tab = {"vehicle_id": np.ones(t.size, int), "t_s": t, "x_m": np.zeros(t.size), "y_m": y,
           "lane": np.ones(t.size, int)}
    s = build(tab)
    assert len(s) == 1
    return int(s.lon[0])


def test_braking_threshold_exactly_08_is_normal():
    assert _braking_case(8.0) == LON_NORMAL  # ratio exactly 0.8: not braking (< 0.8 is)
    assert _braking_case(7.99) == LON_BRAKING
    assert _braking_case(10.0) == LON_NORMAL


def test_split_by_vehicle_70_10_20():
    vs = [straight(v, 2, 100.0 * v, 10.0) for v in range(1, 11)]
    s = build(table(*vs))
    m = split_masks(s, "vehicle")
    assert sorted(set(s.vehicle_id[m["train"]])) == list(range(1, 8))
    assert sorted(set(s.vehicle_id[m["val"]])) == [8]
    assert sorted(set(s.vehicle_id[m["test"]])) == [9, 10]


def test_featurize_scene_equals_sample_builder():
    tab = table(straight(1, 3, 0.0, 10.0), straight(2, 2, 20.0, 9.0), straight(3, 4, -10.0, 11.0))
    s = build(tab)
    keep = tab["t_s"] <= 4.0 + 1e-9
    ids, f = featurize_scene(*(tab[k][keep] for k in ("vehicle_id", "t_s", "x_m", "y_m", "lane")))
    for n, v in enumerate(ids):
        i = at(s, v, 4.0)
        assert np.array_equal(f.hist[n], s.hist[i])
        assert np.array_equal(f.nbrs[n], s.nbrs[i]) and np.array_equal(f.nbrs_mask[n], s.nbrs_mask[i])


def test_featurize_scene_rejects_bad_input():
    from c2ftp_runtime import InputError
    tab = table(straight(1, 3, 0.0, 10.0, t1=3.0))
    args = [tab[k] for k in ("vehicle_id", "t_s", "x_m", "y_m", "lane")]
    bad = [a.copy() for a in args]
    bad[2] = bad[2].astype(float)
    bad[2][3] = np.nan
    with pytest.raises(InputError, match=r"x_m\[3\] = nan is not finite"):  # the first bad row, named
        featurize_scene(*bad)
    with pytest.raises(InputError, match="shape"):
        featurize_scene(args[0], args[1][:-1], *args[2:])
    with pytest.raises(InputError, match="empty"):
        featurize_scene(*(a[:0] for a in args))
    dup = [np.concatenate([a, a[-1:]]) for a in args]
    n = len(args[0])  # the repeated row's index
    with pytest.raises(InputError, match=rf"vehicle 1: t_s\[{n}\] = 3.0 does not increase after 3.0"):
        featurize_scene(*dup)


def test_featurize_scene_ignores_the_clock_origin():
    """Only times relative to the latest row matter: a tracker clock at a Unix epoch, off the
    dt grid by 50 ms, gives the very features of the same tracks timed from 0."""
    tab = table(straight(1, 3, 0.0, 10.0), straight(2, 2, 20.0, 9.0), straight(3, 4, -10.0, 11.0))
    keep = tab["t_s"] <= 4.0 + 1e-9
    args = [tab[k][keep] for k in ("vehicle_id", "t_s", "x_m", "y_m", "lane")]
    ids, f = featurize_scene(*args)
    shifted = list(args)
    shifted[1] = args[1] + 1_734_567_890.05
    ids2, f2 = featurize_scene(*shifted)
    assert len(ids) == 3 and np.array_equal(ids, ids2)
    assert np.array_equal(f.hist, f2.hist) and np.array_equal(f.nbrs_mask, f2.nbrs_mask)
    np.testing.assert_array_equal(f.nbrs, f2.nbrs)


def boundary_scene():
    """Target 1 in lane 2 at y = 0 now; every other vehicle at a fixed offset dy (all move at
    5 m/s). Grid of 4 m cells (exact in binary): half range 24 m."""
    t = np.round(np.arange(-3.0, 1e-9, 0.2), 1)
    rows = [(1, 2, 0.0),
            (11, 2, 2.0),    # (2 + 24) / 4 = 6.5: round half up -> row 7 (half-to-even: 6, the target's)
            (12, 2, 10.0),   # 8.5 -> row 9 (half-to-even: 8)
            (13, 2, -6.0),   # 4.5 -> row 5 (half-to-even: 4)
            (21, 3, 24.0),   # |dy| == half range: outside (|dy| < half range)
            (22, 3, -24.0),  # likewise behind
            (23, 3, 23.5),   # just inside: row 12
            (30, 1, 9.0),    # two in one cell, both 0.25 cell from its centre:
            (31, 1, 7.0)]    # the lower id (30) is kept
    cols = {"vehicle_id": [], "t_s": [], "x_m": [], "y_m": [], "lane": []}
    for vid, lane, dy in rows:
        cols["vehicle_id"].append(np.full(t.size, vid))
        cols["t_s"].append(t)
        cols["x_m"].append(np.full(t.size, (lane - 0.5) * 3.66))
        cols["y_m"].append(dy + 5.0 * (t + 3.0))
        cols["lane"].append(np.full(t.size, lane))
    return {k: np.concatenate(v) for k, v in cols.items()}


@pytest.mark.parametrize("impl", ["numpy", "native"])
def test_featurizer_boundaries_half_cell_range_edge_and_tie_break(impl):
    from dataclasses import replace

    from c2ftp_runtime import backends
    spec = replace(DEFAULT_SPEC, cell_m=4.0)
    assert spec.half_range_m == 24.0
    sc = boundary_scene()
    if impl == "native":
        if backends.backend() != "native":
            pytest.skip("the native core was not built")
        ids, f = backends.featurize_scene(sc["vehicle_id"], sc["t_s"], sc["x_m"], sc["y_m"], sc["lane"], spec)
    else:
        ids, f = featurize_scene(sc["vehicle_id"], sc["t_s"], sc["x_m"], sc["y_m"], sc["lane"], spec)
    i = int(np.flatnonzero(ids == 1)[0])
    own, right, left = 13, 26, 0
    want = {own + 7: 2.0, own + 9: 10.0, own + 5: -6.0, right + 12: 23.5, left + 8: 9.0}
    assert sorted(np.flatnonzero(f.nbrs_mask[i]).tolist()) == sorted(want)
    for cell, dy in want.items():
        assert f.nbrs[i, cell, -1, 1] == pytest.approx(dy, abs=1e-5), cell


def test_grid_tracks_errors_name_the_bad_row():
    from c2ftp_runtime import InputError
    from c2ftp_runtime.featurize import grid_tracks
    vid, step = np.array([5, 7, 7, 8]), np.array([10, 13, 13, 11])
    x = y = np.zeros(4)
    with pytest.raises(InputError, match=r"vehicle 7 has two rows at step 13:"):
        grid_tracks(vid, step, x, y)
    ok = np.array([10, 12, 13, 11])
    bad = np.array([0.0, 1.0, np.nan, 2.0])
    with pytest.raises(InputError, match=r"x\[2\] = nan is not finite"):
        grid_tracks(vid, ok, bad, y)
    with pytest.raises(InputError, match=r"heading_rad\[2\] = inf"):
        grid_tracks(vid, ok, x, y, heading_rad=np.array([0.0, 1.0, np.inf, np.nan]))
    with pytest.raises(InputError, match="no track rows"):
        grid_tracks(vid[:0], ok[:0], x[:0], y[:0])
    g = grid_tracks(vid[:1], ok[:1], x[:1], y[:1])  # one row is a valid table
    assert g.row.shape == (1, 1) and g.lane[0] < 0


def test_feature_spec_from_dict_refuses_unknown_keys_and_window_steps():
    from dataclasses import replace

    from c2ftp_runtime import InputError
    from c2ftp_runtime.featurize import FeatureSpec
    with pytest.raises(InputError, match=r"unknown feature-spec keys \['bogus'\]"):
        FeatureSpec.from_dict({**DEFAULT_SPEC.to_dict(), "bogus": 1})
    assert DEFAULT_SPEC.heading_window_steps == 5
    assert replace(DEFAULT_SPEC, heading_window_s=0.2).heading_window_steps == 1
    assert replace(DEFAULT_SPEC, heading_window_s=0.01).heading_window_steps == 1  # at least one step


def test_turn_in_the_last_second_gives_the_one_second_chord():
    # north at 10 m/s until 0.6 s ago, then east: p(now) - p(now - 1 s) = (6, 4)
    t = np.round(np.arange(-3.0, 1e-9, 0.2), 1)
    x = np.where(t > -0.6, 10.0 * (t + 0.6), 0.0)
    y = np.where(t > -0.6, 0.0, 10.0 * (t + 0.6))
    ids, f = featurize_scene(np.full(t.size, 1), t, x, y)
    assert f.forward_xy[0] == pytest.approx(np.array([6.0, 4.0]) / np.hypot(6.0, 4.0), abs=1e-9)


def test_a_neighbour_without_the_full_history_stays_out():
    # neighbour 2 appeared 2.8 s ago (15 steps): not a candidate; neighbour 3 has 3 s (16)
    t = np.round(np.arange(-3.0, 1e-9, 0.2), 1)
    short = t > -2.9
    rows = [(1, t, 2, 0.0), (2, t[short], 2, 10.0), (3, t, 2, -10.0)]
    cols = {k: [] for k in ("vehicle_id", "t_s", "x_m", "y_m", "lane")}
    for vid, tt, lane, dy in rows:
        cols["vehicle_id"].append(np.full(tt.size, vid)); cols["t_s"].append(tt)
        cols["x_m"].append(np.full(tt.size, 5.49)); cols["y_m"].append(dy + 8.0 * (tt + 3.0))
        cols["lane"].append(np.full(tt.size, lane))
    sc = {k: np.concatenate(v) for k, v in cols.items()}
    ids, f = featurize_scene(sc["vehicle_id"], sc["t_s"], sc["x_m"], sc["y_m"], sc["lane"])
    assert ids.tolist() == [1, 3]
    behind = 13 + int(np.floor((-10.0 + DEFAULT_SPEC.half_range_m) / DEFAULT_SPEC.cell_m + 0.5))
    assert np.flatnonzero(f.nbrs_mask[0]).tolist() == [behind]


@pytest.mark.parametrize("target_lane,other_lane", [(0, 1), (1, 0)])
def test_lane_id_zero_is_a_lane(target_lane, other_lane):
    # the other car is only 1 m aside (lateral rule: own column) but one lane id off:
    # lane ids decide, lane 0 included
    t = np.round(np.arange(-3.0, 1e-9, 0.2), 1)
    sc = {"vehicle_id": np.repeat([1, 2], t.size), "t_s": np.tile(t, 2),
          "x_m": np.repeat([0.0, 1.0 if other_lane > target_lane else -1.0], t.size),
          "y_m": np.concatenate([8.0 * (t + 3.0), 10.0 + 8.0 * (t + 3.0)]),
          "lane": np.repeat([target_lane, other_lane], t.size)}
    ids, f = featurize_scene(sc["vehicle_id"], sc["t_s"], sc["x_m"], sc["y_m"], sc["lane"])
    row = int(np.floor((10.0 + DEFAULT_SPEC.half_range_m) / DEFAULT_SPEC.cell_m + 0.5))
    col = 2 if other_lane > target_lane else 0
    assert np.flatnonzero(f.nbrs_mask[int(np.flatnonzero(ids == 1)[0])]).tolist() == [col * 13 + row]


def test_featurize_is_the_same_in_any_chunking():
    from c2ftp_runtime.featurize import featurize, grid_tracks, on_grid, window_complete
    rng = np.random.default_rng(3)
    rows = []
    for v in range(40):  # vehicle v enters at 0.4 v s: each step group ends with a newcomer
        t = np.round(np.arange(0.4 * v, 0.4 * v + 12.0 + 1e-9, 0.2), 1)
        lane = int(rng.integers(1, 4))
        rows.append((np.full(t.size, v), t, np.full(t.size, (lane - 0.5) * 3.66), rng.uniform(0, 40) + 9.0 * t,
                     np.full(t.size, lane)))
    vid, t, x, y, lane = (np.concatenate(c) for c in zip(*rows))
    steps, _ = on_grid(t, 0.2)
    g = grid_tracks(vid, steps, x, y, lane)
    av, as_ = np.nonzero(window_complete(g.present, 15, 0))
    one = featurize(g, av, as_)
    assert one.nbrs_mask.sum() > 1000
    for chunk in (1, 7):
        other = featurize(g, av, as_, chunk=chunk)
        assert np.array_equal(one.nbrs, other.nbrs) and np.array_equal(one.nbrs_mask, other.nbrs_mask)


def test_featurize_scene_computes_in_float64_from_any_caller_dtype():
    """A tracker handing over float32 times and positions and int32 ids and lanes gets the
    very features of the same values upcast to float64 / int64 (every sum and rotation in
    float64); wrong shapes and anchors without a history are refused, named."""
    from c2ftp_runtime import InputError
    from c2ftp_runtime.featurize import featurize, grid_tracks
    tab = table(straight(1, 3, 0.0, 10.0), straight(2, 2, 20.0, 9.0), straight(3, 4, -10.0, 11.0))
    keep = tab["t_s"] <= 4.0 + 1e-9
    narrow = [tab["vehicle_id"][keep].astype(np.int32), tab["t_s"][keep].astype(np.float32),
              (tab["x_m"][keep] + 1234.5).astype(np.float32), (tab["y_m"][keep] + 3.3e5).astype(np.float32),
              tab["lane"][keep].astype(np.int32)]
    wide = [narrow[0].astype(np.int64), narrow[1].astype(np.float64), narrow[2].astype(np.float64),
            narrow[3].astype(np.float64), narrow[4].astype(np.int64)]
    ids_n, f_n = featurize_scene(*narrow)
    ids_w, f_w = featurize_scene(*wide)
    assert ids_n.size == 3 and np.array_equal(ids_n, ids_w)
    for k in ("hist", "nbrs", "nbrs_mask", "origin_xy", "forward_xy"):
        np.testing.assert_array_equal(getattr(f_n, k), getattr(f_w, k), err_msg=k)
    with pytest.raises(InputError, match=r"lane has shape \(2,\), expected \(3,\) like vehicle_id"):
        grid_tracks(np.array([1, 1, 1]), np.array([0, 1, 2]), np.zeros(3), np.zeros(3), lane=np.zeros(2, int))
    g = grid_tracks(np.array([1, 1, 1]), np.array([0, 1, 2]), np.zeros(3), np.arange(3.0))
    with pytest.raises(InputError, match=r"an anchor lacks the full history of 16 steps at dt 0.2 s"):
        featurize(g, np.array([0]), np.array([2]), DEFAULT_SPEC)
