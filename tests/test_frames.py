"""Target frames (runtime/frames.py, docs/FRAMES.md) on cases with known answers: a road
bent into a circle, motion along 30 degrees, a scene moved by a known rigid transform."""
from __future__ import annotations

import numpy as np
import pytest

from c2ftp_runtime import DEFAULT_BUNDLE

from c2ftp_runtime import DEFAULT_SPEC
from c2ftp_runtime.featurize import featurize_scene
from c2ftp_runtime.frames import forward_from_heading, from_frame, to_frame

from .conftest import ROOT

T = np.round(np.arange(-3.0, 1e-9, 0.2), 1)  # 16 steps ending now
SHIPPED = DEFAULT_BUNDLE


def test_to_frame_known_values_and_inverse():
    fx, fy = forward_from_heading(np.array([np.deg2rad(30.0)]))
    # one metre ahead along 30 degrees is (0, 1); one metre to the right of it is (1, 0)
    ahead = (np.cos(np.deg2rad(30)), np.sin(np.deg2rad(30)))
    right = (np.sin(np.deg2rad(30)), -np.cos(np.deg2rad(30)))
    for (px, py), want in ((ahead, (0.0, 1.0)), (right, (1.0, 0.0))):
        lx, ly = to_frame(5.0, -2.0, fx, fy, 5.0 + px, -2.0 + py)
        assert lx[0] == pytest.approx(want[0], abs=1e-12) and ly[0] == pytest.approx(want[1], abs=1e-12)
    rng = np.random.default_rng(0)
    x, y = rng.normal(size=50) * 30, rng.normal(size=50) * 30
    bx, by = from_frame(5.0, -2.0, fx, fy, *to_frame(5.0, -2.0, fx, fy, x, y))
    assert np.max(np.abs(bx - x)) < 1e-12 and np.max(np.abs(by - y)) < 1e-12
    # a pi/2 heading is an exact translation (road-frame data stay bit for bit)
    fx, fy = forward_from_heading(np.array([np.pi / 2]))
    assert (fx[0], fy[0]) == (0.0, 1.0)


def scene(tracks):
    cols = {k: np.concatenate([tr[k] for tr in tracks]) for k in tracks[0]}
    return cols


def track(vid, x, y, lane=-1, heading=np.nan):
    n = T.size
    return {"vehicle_id": np.full(n, vid), "t_s": T, "x_m": np.asarray(x, float), "y_m": np.asarray(y, float),
            "lane": np.full(n, lane), "heading_rad": np.broadcast_to(heading, (n,)).astype(float)}


def test_motion_frame_along_30_degrees():
    a = np.deg2rad(30.0)
    s = 12.0 * (T + 3.0)  # 12 m/s
    sc = scene([track(1, 40 + s * np.cos(a), 7 + s * np.sin(a)),
                track(2, 40 + (s + 10) * np.cos(a) - 3.7 * np.sin(a),   # 10 m ahead, one lane left
                      7 + (s + 10) * np.sin(a) + 3.7 * np.cos(a))])
    ids, f = featurize_scene(sc["vehicle_id"], sc["t_s"], sc["x_m"], sc["y_m"])
    i = int(np.flatnonzero(ids == 1)[0])
    assert f.forward_xy[i] == pytest.approx([np.cos(a), np.sin(a)], abs=1e-12)
    assert np.allclose(f.hist[i, :, 0], 0.0, atol=1e-5)
    assert np.allclose(f.hist[i, :, 1], 12.0 * T, atol=1e-4)
    row = int(np.floor((10.0 + DEFAULT_SPEC.half_range_m) / DEFAULT_SPEC.cell_m + 0.5))
    assert np.flatnonzero(f.nbrs_mask[i]).tolist() == [0 * 13 + row]  # left column, lateral rule
    assert f.nbrs[i, row, -1] == pytest.approx([-3.7, 10.0], abs=1e-4)


OMEGA = 10.0 / 60.0  # rad/s: 10 m/s on the 60 m lane; every car keeps its angle to the target


def ring(vid, radius, ang_now, lane, direction=1):
    """A vehicle on a circle about the origin at angle ``ang_now`` (rad, relative to the
    target) now, counter-clockwise (direction 1) or not, with the lane direction (the
    circle's tangent) as its heading."""
    ang = ang_now + direction * OMEGA * T
    heading = ang + direction * np.pi / 2
    return track(vid, radius * np.cos(ang), radius * np.sin(ang), lane, heading)


def test_curved_road_lanes_give_columns_and_oncoming_traffic_is_left_out():
    # a ring road of radius 60 m: lane 1 (left, inner) r = 56.3, lane 2 r = 60, lane 3 r = 63.7
    sc = scene([ring(1, 60.0, 0.0, 2),          # target
                ring(2, 60.0, 20 / 60, 2),      # 20 m of arc ahead, own lane
                ring(3, 56.3, 10 / 60, 1),      # left lane, ~10 m ahead
                ring(4, 63.7, -15 / 60, 3),     # right lane, ~15 m behind
                ring(5, 67.4, 0.08, 1, direction=-1)])  # oncoming, 5 m ahead, lane id 1 of its road
    ids, f = featurize_scene(sc["vehicle_id"], sc["t_s"], sc["x_m"], sc["y_m"], sc["lane"],
                             heading_rad=sc["heading_rad"])
    i = int(np.flatnonzero(ids == 1)[0])
    half, cell = DEFAULT_SPEC.half_range_m, DEFAULT_SPEC.cell_m
    # own-lane neighbour: on the chord 20 m of arc ahead, y' = R sin(20/R), x' = -R(1 - cos(20/R))
    # (the road bends left): 3.3 m aside, yet in the own column by its lane id
    y2, x2 = 60 * np.sin(20 / 60), -60 * (1 - np.cos(20 / 60))
    r2 = int(np.floor((y2 + half) / cell + 0.5))
    y3 = 56.3 * np.sin(10 / 60)
    r3 = int(np.floor((y3 + half) / cell + 0.5))
    y4 = -63.7 * np.sin(15 / 60)
    r4 = int(np.floor((y4 + half) / cell + 0.5))
    assert sorted(np.flatnonzero(f.nbrs_mask[i]).tolist()) == sorted([13 + r2, 0 + r3, 26 + r4])
    assert f.nbrs[i, 13 + r2, -1] == pytest.approx([x2, y2], abs=1e-4)
    # the target frame follows the lane: its history bends with the ring, ending at (0, 0)
    ang = -30.0 / 60.0  # 3 s back at 10 m/s
    assert f.hist[i, 0] == pytest.approx([-60 * (1 - np.cos(ang)), 60 * np.sin(ang)], abs=1e-4)
    j = int(np.flatnonzero(ids == 5)[0])  # the oncoming car sees nobody driving its way
    assert not f.nbrs_mask[j].any()
    # without lane ids the columns come from the lateral offset in lane widths, and on a 60 m
    # curve that goes wrong: the own-lane car 20 m ahead (3.3 m aside) lands in the left
    # column, the right-lane car 15 m behind (1.9 m aside) in the own column -- the limit
    # docs/FRAMES.md states (give lane ids on curves)
    ids, g = featurize_scene(sc["vehicle_id"], sc["t_s"], sc["x_m"], sc["y_m"], heading_rad=sc["heading_rad"])
    i = int(np.flatnonzero(ids == 1)[0])
    assert sorted(np.flatnonzero(g.nbrs_mask[i]).tolist()) == sorted([0 + r2, 0 + r3, 13 + r4])


def rigid(sc, angle, shift):
    c, s = np.cos(angle), np.sin(angle)
    out = dict(sc)
    out["x_m"] = shift[0] + c * sc["x_m"] - s * sc["y_m"]
    out["y_m"] = shift[1] + s * sc["x_m"] + c * sc["y_m"]
    if "heading_rad" in sc:
        out["heading_rad"] = sc["heading_rad"] + angle
    return out


def sample_scene():
    from c2ftp.data.track_csv import read_track_csv
    tr = read_track_csv(ROOT / "c2ftp" / "assets" / "ngsim_us101_sample.csv")
    # the densest moment of the sample
    times = np.unique(np.round(tr.t_s, 1))
    best = max(times[40:-40:25], key=lambda t: np.sum(np.isclose(tr.t_s, t)))
    sel = (tr.t_s <= best + 1e-6) & (tr.t_s > best - 3.05)
    return {"vehicle_id": tr.vehicle_id[sel], "t_s": tr.t_s[sel], "x_m": tr.x_m[sel], "y_m": tr.y_m[sel],
            "lane": tr.lane[sel], "heading_rad": np.full(sel.sum(), np.pi / 2)}


@pytest.mark.parametrize("with_heading", [True, False])
def test_world_frame_predictions_move_with_the_scene(with_heading):
    from c2ftp_runtime import Predictor
    sc = sample_scene()
    if not with_heading:
        sc.pop("heading_rad")
    angle, shift = 2.1, (3.0e3, -1.2e3)
    moved = rigid(sc, angle, shift)
    p = Predictor(SHIPPED, steps=3, k=4, seed=5)
    def run(s):
        return p.predict_tracks(s["vehicle_id"], s["t_s"], s["x_m"], s["y_m"], s["lane"],
                                heading_rad=s.get("heading_rad"))
    a, b = run(sc), run(moved)
    assert a.vehicle_ids.size >= 5 and np.array_equal(a.vehicle_ids, b.vehicle_ids)
    c, s = np.cos(angle), np.sin(angle)
    w = a.trajectories_xy
    want = np.stack([shift[0] + c * w[..., 0] - s * w[..., 1], shift[1] + s * w[..., 0] + c * w[..., 1]], -1)
    assert np.max(np.abs(b.trajectories_xy - want)) <= 1e-4
    # and in the target frames nothing moved
    assert np.max(np.abs(a.prediction.trajectories - b.prediction.trajectories)) <= 1e-4
    # the caller-frame trajectories start next to each target's position now
    first = b.trajectories_xy[:, :, 0]
    assert np.max(np.linalg.norm(first - b.origin_xy[:, None], axis=-1)) < 15.0


def test_to_caller_rejects_wrong_shapes():
    from c2ftp_runtime import InputError, Predictor
    sc = sample_scene()
    tp = Predictor(SHIPPED, steps=3, k=2).predict_tracks(sc["vehicle_id"], sc["t_s"], sc["x_m"], sc["y_m"])
    with pytest.raises(InputError, match=r"expected \["):
        tp.to_caller(np.zeros((tp.vehicle_ids.size + 1, 3, 2)))


def test_road_frame_samples_are_plain_differences_bit_for_bit():
    """NGSIM / highD readers give heading pi/2: every sample is the old translation-only
    sample, exactly (float32 of x - x_now and y - y_now)."""
    from c2ftp.data.samples import build_recording
    from c2ftp.data.track_csv import read_track_csv
    tr = read_track_csv(ROOT / "c2ftp" / "assets" / "ngsim_us101_sample.csv")
    s = build_recording("r", tr.vehicle_id, tr.t_s, tr.x_m, tr.y_m, tr.lane,
                        heading_rad=np.full(len(tr), np.pi / 2))
    assert len(s) > 100 and s.nbrs_mask.any()
    key = {(int(v), round(float(t), 1)): i for i, (v, t) in enumerate(zip(tr.vehicle_id, tr.t_s))}
    rng = np.random.default_rng(0)
    for j in rng.choice(len(s), 20, replace=False):
        v, t0 = int(s.vehicle_id[j]), round(float(s.t_s[j]), 1)
        o = key[(v, t0)]
        fut = [key[(v, round(t0 + 0.2 * k, 1))] for k in range(1, 26)]
        want = np.stack([tr.x_m[fut] - tr.x_m[o], tr.y_m[fut] - tr.y_m[o]], -1).astype(np.float32)
        assert np.array_equal(s.fut[j], want)
        hist = [key[(v, round(t0 - 0.2 * k, 1))] for k in range(15, -1, -1)]
        want = np.stack([tr.x_m[hist] - tr.x_m[o], tr.y_m[hist] - tr.y_m[o]], -1).astype(np.float32)
        assert np.array_equal(s.hist[j], want)


def test_commonroad_lane_numbers_follow_the_road_where_adjacency_is_missing():
    from c2ftp.data.commonroad import _lane_numbers
    def ll(left=None, right=None, succ=(), pred=()):
        return {"adj_left": left, "adj_right": right, "succ": list(succ), "pred": list(pred)}
    # two lanes A (left) | B, continued by C and D that the map gives no adjacency, then a
    # lone lanelet E after D; F has neither neighbours nor links (lane 1)
    lanelets = {1: ll(right=2, succ=[3]), 2: ll(left=1, succ=[4]), 3: ll(pred=[1]), 4: ll(pred=[2], succ=[5]),
                5: ll(pred=[4]), 6: ll()}
    assert _lane_numbers(lanelets) == {1: 1, 2: 2, 3: 1, 4: 2, 5: 2, 6: 1}
    # successors fill in what has no predecessor with a number
    lanelets = {1: ll(right=2), 2: ll(left=1), 3: ll(succ=[2])}
    assert _lane_numbers(lanelets)[3] == 2


def test_feature_spec_defaults_are_the_documented_ones_and_the_shipped_bundles():
    import dataclasses
    import json
    s = DEFAULT_SPEC
    # CS-LSTM grid: 13 cells of 15 ft by 3 lanes, 3 s history / 5 s future at 5 Hz (docs/DESIGN.md §1)
    assert (s.grid_rows, s.grid_cols, s.cell_m, s.dt_s) == (13, 3, 15 * 0.3048, 0.2)
    assert (s.num_hist_steps, s.num_fut_steps) == (16, 25)
    # frame rule (docs/FRAMES.md)
    assert (s.lane_width_m, s.heading_window_s, s.min_motion_m, s.max_heading_diff_deg) == (3.7, 1.0, 1.0, 60.0)
    assert s.lane_mismatch_m == 5.5
    with pytest.raises(dataclasses.FrozenInstanceError):
        s.cell_m = 5.0
    # the shipped bundles were built with exactly these rules: training and runtime agree
    shipped = sorted(DEFAULT_BUNDLE.parent.glob("c2ftp-edge*"))
    assert shipped, DEFAULT_BUNDLE.parent
    for b in shipped:
        spec = json.loads((b / "manifest.json").read_text())["feature_spec"]
        assert spec == s.to_dict(), b.name


def test_motion_frame_uses_the_last_second_then_the_whole_history_then_plus_y():
    # 1: north for 2 s, then east for the last second: the frame points east
    # 2: east for 2.4 s, then creeping 0.6 m north in the last second (< 1 m): the whole
    #    3 s history decides (mostly east)
    # 3: standing: +y, and unknown -- so it still counts as a neighbour of anybody
    n = T.size
    late = T > -1.0 + 1e-9
    x1 = np.where(late, 10.0 * (T + 1.0), 0.0)
    y1 = np.where(late, 0.0, 10.0 * (T + 1.0))
    x2 = np.where(late, 0.0, 8.0 * (T + 1.0))
    y2 = np.where(late, 0.6 * (T + 1.0), 0.0) + 50.0
    sc = scene([track(1, x1, y1), track(2, x2, y2), track(3, np.full(n, 5.0), np.full(n, -3.0))])
    ids, f = featurize_scene(sc["vehicle_id"], sc["t_s"], sc["x_m"], sc["y_m"])
    fw = {int(v): f.forward_xy[i] for i, v in enumerate(ids)}
    assert fw[1] == pytest.approx([1.0, 0.0], abs=1e-12)
    d = np.array([0.0 - (-16.0), 0.6 - 0.0])  # p(now) - p(-3 s) of vehicle 2
    assert fw[2] == pytest.approx(d / np.linalg.norm(d), abs=1e-12)
    assert fw[3] == pytest.approx([0.0, 1.0], abs=1e-12)
    # car 1 is now at (10, 0) heading east: the standing car at (5, -3) is 5 m behind it and
    # 3 m to its right -> right column (lateral rule), 5 m back
    i = int(np.flatnonzero(ids == 1)[0])
    row = int(np.floor((-5.0 + DEFAULT_SPEC.half_range_m) / DEFAULT_SPEC.cell_m + 0.5))
    assert np.flatnonzero(f.nbrs_mask[i]).tolist() == [26 + row]
    assert f.nbrs[i, 26 + row, -1] == pytest.approx([3.0, -5.0], abs=1e-5)


def test_neighbours_beyond_the_heading_limit_are_left_out_and_within_it_kept():
    # target along +y; neighbours 10 m ahead in the own lane driving 55 and 65 degrees off
    out = []
    for deg in (55.0, 65.0):
        a = np.deg2rad(90.0 - deg)
        sc = scene([track(1, np.zeros(T.size), 12.0 * (T + 3.0)),
                    track(2, 12.0 * (T + 3.0) * np.cos(a) - 30 * np.cos(a),
                          36.0 + 10.0 + 12.0 * (T + 3.0) * np.sin(a) - 30 * np.sin(a))])
        ids, f = featurize_scene(sc["vehicle_id"], sc["t_s"], sc["x_m"], sc["y_m"])
        out.append(bool(f.nbrs_mask[int(np.flatnonzero(ids == 1)[0])].any()))
    assert out == [True, False]


def test_lane_ids_of_another_road_do_not_make_a_neighbour():
    # target in lane 2; lane-1 cars 10 m ahead: one beside it (3.7 m left: its column), one on
    # a parallel road 40 m to the left whose lanes are numbered 1.. too, one 3.7 + 5.4 m left
    # (within lane_mismatch_m of the left column: kept) and one 3.7 + 5.6 m left (left out)
    y = 12.0 * (T + 3.0)
    def at(vid, dx, dy, lane):
        return track(vid, np.full(T.size, dx), y + dy, lane, np.pi / 2)
    for dx, want in ((-3.7, True), (-40.0, False), (-9.1, True), (-9.3, False)):
        sc = scene([at(1, 0.0, 0.0, 2), at(2, dx, 10.0, 1)])
        ids, f = featurize_scene(sc["vehicle_id"], sc["t_s"], sc["x_m"], sc["y_m"], sc["lane"],
                                 heading_rad=sc["heading_rad"])
        got = bool(f.nbrs_mask[int(np.flatnonzero(ids == 1)[0])].any())
        assert got == want, dx


def test_forward_from_heading_computes_in_float64_whatever_the_input():
    """A map's headings handed over as float32 still give float64 axes (the frames the
    featurizer rotates world coordinates with): cos/sin of the float32 value, in float64."""
    from c2ftp_runtime.frames import forward_from_heading
    h32 = np.array([0.3, 2.0], np.float32)
    fx, fy = forward_from_heading(h32)
    h = h32.astype(np.float64)
    assert fx.dtype == np.float64 and fy.dtype == np.float64
    np.testing.assert_allclose(fx, np.cos(h), rtol=0, atol=1e-15)
    np.testing.assert_allclose(fy, np.sin(h), rtol=0, atol=1e-15)
