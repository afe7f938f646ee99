"""Samples along the caller's lane paths (c2ftp_runtime/lane_paths.py), on paths whose rollouts
are known by construction: a quarter circle of radius 20 m followed at 8 m/s lands at arc length
v t on the circle; a braking rollout stops where v^2 / 2|a| says; a straight lane fires nothing
and leaves every sample bit for bit; a curving one replaces exactly the last m and says so.
Torch-free."""
from __future__ import annotations

import numpy as np
import pytest

from c2ftp_runtime import DEFAULT_BUNDLE, InputError, LanePathMix, Predictor
from c2ftp_runtime.lane_paths import (check_entries, check_paths, mix_lane_paths, paths_in_frames, paths_per_target,
                                      rollout, turn_rad, turn_rads)

DT, T_F = 0.2, 25
R, V = 20.0, 8.0


def quarter_circle(r=R, n=400, left=True, start_back_m=0.0):
    """Target frame (y along travel, x to the right): from the origin along +y, turning left
    (towards -x) on a circle of radius r through 90 degrees; ``start_back_m`` of straight lane
    before the origin."""
    a = np.linspace(0.0, np.pi / 2, n)
    x = (-r + r * np.cos(a)) if left else (r - r * np.cos(a))
    pts = np.stack([x, r * np.sin(a)], -1)
    if start_back_m:
        pts = np.concatenate([[[0.0, -start_back_m]], pts])
    return pts


def on_circle(s, r=R):
    a = s / r
    return np.stack([-r + r * np.cos(a), r * np.sin(a)], -1)


def test_rollout_on_a_quarter_circle_lands_at_arc_length_v_t():
    got = rollout(quarter_circle(), V, 0.0, T_F, DT)
    s = np.minimum(V * np.arange(1, T_F + 1) * DT, R * np.pi / 2)  # clamped at the path's end
    np.testing.assert_allclose(got, on_circle(s), atol=2e-3)  # 400 chords of a 31 m arc


def test_rollout_starts_from_the_nearest_point_of_a_path_that_begins_behind():
    got = rollout(quarter_circle(start_back_m=15.0), V, 0.0, T_F, DT)
    np.testing.assert_allclose(got, rollout(quarter_circle(), V, 0.0, T_F, DT), atol=1e-9)


def test_braking_rollout_stops_at_v_squared_over_2a_and_never_goes_back():
    got = rollout(quarter_circle(), 6.0, -3.0, T_F, DT)  # stops after 2 s at 6 m
    np.testing.assert_allclose(got[9], on_circle(6.0), atol=2e-3)
    np.testing.assert_array_equal(got[10:], np.repeat(got[9:10], T_F - 10, axis=0))
    s = np.hypot(*np.diff(np.concatenate([[[0.0, 0.0]], got]), axis=0).T)
    assert np.all(s >= 0) and got[0, 1] == pytest.approx(6.0 * 0.2 - 1.5 * 0.04, abs=1e-3)


def test_turn_is_the_heading_change_end_to_end():
    assert turn_rad(quarter_circle()) == pytest.approx(np.pi / 2, abs=1.2 / R)  # each end: a chord of ~1 m, its tangent 0.5 m in
    a = np.linspace(0.0, 1.5 * np.pi, 600)  # three quarters of a circle: wrapped, a quarter the other way
    assert turn_rad(np.stack([-R + R * np.cos(a), R * np.sin(a)], -1)) == pytest.approx(0.5 * np.pi, abs=1.2 / R)
    a = np.linspace(0.0, np.pi, 600)  # a U-turn reads pi (not -pi, not 0)
    assert turn_rad(np.stack([-R + R * np.cos(a), R * np.sin(a)], -1)) == pytest.approx(np.pi, abs=1.2 / R)
    h = np.radians(np.linspace(170.0, 190.0, 50))  # 20 degrees left across the -x axis (the +-pi cut)
    across = np.cumsum(np.stack([np.cos(h), np.sin(h)], -1), axis=0)
    assert turn_rad(across) == pytest.approx(np.radians(20.0), abs=0.02)
    jog = np.array([[0.0, 0.0], [0.05, 0.01], [0.0, 0.3], [0.0, 60.0]])  # 5 cm of tracker jitter first
    assert turn_rad(jog) < 0.01  # the heading is read over a metre, not the first segment
    right = quarter_circle(left=False)  # a right turn reads the same
    assert turn_rad(right) == pytest.approx(np.pi / 2, abs=1.2 / R)
    assert turn_rad(np.array([[0.0, 0.0], [0.0, 50.0], [0.1, 100.0]])) == pytest.approx(0.002, abs=1e-3)
    assert turn_rad(np.array([[0.0, 0.0], [0.0, 0.3]])) == 0.0  # no segment of 0.5 m


def moving_hist(v=V, n=16):
    """A target driving along +y at v m/s, at the origin now: [1, n, 2]."""
    return np.stack([np.zeros(n), v * DT * (np.arange(n) - (n - 1))], -1)[None].astype(np.float32)


def test_mix_replaces_the_last_m_with_paths_in_order_and_each_acceleration():
    traj = np.random.default_rng(0).normal(size=(1, 20, T_F, 2)).astype(np.float32)
    paths = [[quarter_circle(left=False), quarter_circle()]]
    mix = LanePathMix(share=0.3, accels_mps2=(0.0, -2.0))  # m = 6 of 4 rollouts
    out, n, kin = mix_lane_paths(traj, moving_hist(), paths, mix, DT, kinematic=np.array([4]))
    assert n.tolist() == [4] and kin.tolist() == [0]
    np.testing.assert_array_equal(out[0, :16], traj[0, :16])
    want = [rollout(p, V, a, T_F, DT) for p in paths[0] for a in (0.0, -2.0)]
    np.testing.assert_allclose(out[0, 16:], np.array(want, np.float32), atol=1e-4)
    assert not np.array_equal(traj, out) and out is not traj


def test_a_lane_that_does_not_curve_leaves_the_samples_alone_and_a_standing_target_pulls_away():
    traj = np.random.default_rng(1).normal(size=(2, 20, T_F, 2)).astype(np.float32)
    straight = np.array([[0.0, -5.0], [0.0, 100.0]])
    hist = np.concatenate([moving_hist(), moving_hist(v=0.0)])
    paths = [[straight], [quarter_circle()]]
    out, n, _ = mix_lane_paths(traj, hist, paths, LanePathMix(pull_away_mps2=()), DT)
    assert out is traj and n.tolist() == [0, 0]  # no pull-away: the standing car is left alone too
    out, n, _ = mix_lane_paths(traj, hist, [[straight], [straight]], LanePathMix(), DT)
    assert out is traj and n.tolist() == [0, 0]  # straight lanes: nobody
    mix = LanePathMix()
    out, n, _ = mix_lane_paths(traj, hist, paths, mix, DT)
    assert n.tolist() == [0, 4] and mix.pull_away_mps2 == (0.5, 1.0, 1.4, 1.7)
    np.testing.assert_array_equal(out[0], traj[0])
    np.testing.assert_array_equal(out[1, :16], traj[1, :16])
    for j, a in enumerate(mix.pull_away_mps2):  # from rest: a t^2 / 2 of arc, chord 2 R sin(s / 2R)
        s_5 = 0.5 * a * (T_F * DT) ** 2
        assert np.hypot(*out[1, 16 + j, -1]) == pytest.approx(2 * R * np.sin(s_5 / (2 * R)), abs=0.02)
        s_1 = 0.5 * a * 1.0 ** 2
        assert np.hypot(*out[1, 16 + j, 4]) == pytest.approx(s_1, abs=0.01)
    with pytest.raises(InputError, match=r"pull_away_mps2 \[-1.0\]; expected accelerations > 0"):
        LanePathMix(pull_away_mps2=(-1.0,))


def test_kinematic_samples_beyond_the_lane_rollouts_keep_their_count():
    traj = np.zeros((1, 20, T_F, 2), np.float32)
    mix = LanePathMix(share=0.05, accels_mps2=(0.0,))  # m = 1
    _, n, kin = mix_lane_paths(traj, moving_hist(), [[quarter_circle()]], mix, DT, kinematic=np.array([4]))
    assert n.tolist() == [1] and kin.tolist() == [3]


@pytest.fixture(scope="module")
def predictor():
    return Predictor(DEFAULT_BUNDLE, steps=1, threads=1)


def scene(rotate_rad=0.7, offset=(120.0, -40.0)):
    """Two vehicles in a rotated world frame: vehicle 5 driving at 8 m/s towards a left
    quarter-circle lane, vehicle 9 parked 30 m aside. -> tracks and vehicle 5's lane in the
    world frame, the rotation used."""
    c, s = np.cos(rotate_rad), np.sin(rotate_rad)
    rot = np.array([[c, -s], [s, c]])
    t = np.round(np.arange(0, 3.2, 0.2), 1)
    own = np.stack([np.zeros_like(t), V * (t - t[-1])], -1)  # along +y' of its frame, at 0 now
    world = lambda p: p @ rot.T + np.asarray(offset)  # noqa: E731
    # its frame: x' right of travel, y' along it; in a right-handed world frame with travel
    # along +y, "right" is +x: the frame's axes are the world's, then rotated
    w_own = world(own)
    w_park = world(np.stack([np.full_like(t, -30.0), np.zeros_like(t)], -1))
    tracks = dict(vehicle_id=np.r_[np.full(t.size, 5), np.full(t.size, 9)], t_s=np.r_[t, t],
                  x_m=np.r_[w_own[:, 0], w_park[:, 0]], y_m=np.r_[w_own[:, 1], w_park[:, 1]])
    return tracks, world(quarter_circle())


def test_predict_tracks_follows_a_world_frame_lane_and_reports_the_samples(predictor):
    tracks, lane = scene()
    plain = predictor.predict_tracks(**tracks, seed=3)
    x9, y9 = tracks["x_m"][-1], tracks["y_m"][-1]  # vehicle 9 now (its rows come last)
    straight = np.array([[x9, y9], [x9 + 60.0, y9 + 60.0]])
    got = predictor.predict_tracks(**tracks, seed=3, lane_paths={5: [lane], 9: [straight], 77: [lane]})
    i5, i9 = (int(np.flatnonzero(got.vehicle_ids == v)[0]) for v in (5, 9))
    m = min(round(predictor.k * LanePathMix().share), len(LanePathMix().accels_mps2))  # one path: 4 rollouts
    assert m == 4 and got.prediction.lane_path_samples.tolist() == [m if i == i5 else 0 for i in range(2)]
    # vehicle 9's lane does not curve: untouched; vehicle 5's first K - m are the model's, bit for bit
    np.testing.assert_array_equal(got.prediction.trajectories[i9], plain.prediction.trajectories[i9])
    k = predictor.k
    np.testing.assert_array_equal(got.prediction.trajectories[i5, :k - m], plain.prediction.trajectories[i5, :k - m])
    # its constant-speed rollout, back in the world frame, lies on the world lane at v t
    xy = got.trajectories_xy[i5, k - m]
    d = np.min(np.hypot(xy[:, None, 0] - lane[None, :, 0], xy[:, None, 1] - lane[None, :, 1]), axis=1)
    assert d.max() < 0.05
    assert np.hypot(*(xy[4] - lane[0])) == pytest.approx(2 * R * np.sin(V * 1.0 / (2 * R)), abs=0.01)  # 8 m of arc


def test_bad_lane_paths_are_refused_naming_the_vehicle_and_what_was_expected(predictor):
    tracks, lane = scene()
    for bad, match in (({5: [lane[:, :1]]}, r"lane_paths\[5\]\[0\]: a path of shape \[400, 1\]; expected a polyline"),
                       ({5: [np.full((3, 2), np.nan)]}, r"lane_paths\[5\]\[0\]: a path with non-finite points"),
                       ({5: [np.ones((4, 2))]}, r"points all coincide"),
                       ({5: lane}, r"lane_paths\[5\]: ndarray; expected a list of polylines"),
                       ([lane], r"lane_paths: list; expected a dict")):
        with pytest.raises(InputError, match=match):
            predictor.predict_tracks(**tracks, lane_paths=bad)
    h = moving_hist()
    nb, mk = np.zeros((1, 39, 16, 2), np.float32), np.zeros((1, 39), bool)
    with pytest.raises(InputError, match=r"lane_paths: 2 entries; expected None or one entry per target \(1\)"):
        predictor.predict(h, nb, mk, lane_paths=[None, None])
    for bad in ({0: None}, (p for p in [None]), np.zeros((1, 3, 2))):
        with pytest.raises(InputError, match=r"lane_paths: (dict|generator|ndarray); expected None or one entry"):
            predictor.predict(h, nb, mk, lane_paths=bad)
    with pytest.raises(InputError, match=r"share 0; expected a share of K"):
        LanePathMix(share=0)
    with pytest.raises(InputError, match=r"expected at least one acceleration <= 0"):
        LanePathMix(accels_mps2=(1.0,))


def test_scene_predictor_passes_lane_paths_and_reports_them_per_object(predictor):
    from c2ftp_runtime import ScenePredictor
    tracks, lane = scene()
    sp = ScenePredictor(predictor=predictor)
    for t in np.unique(tracks["t_s"]):
        m = tracks["t_s"] == t
        sp.update(float(t), tracks["vehicle_id"][m], tracks["x_m"][m], tracks["y_m"][m])
    out = sp.predict(seed=3, lane_paths={5: [lane]})
    assert out.of(5)["lane_path_samples"] == 4 and out.of(9)["lane_path_samples"] == 0
    assert sp.predict(seed=3).of(5)["lane_path_samples"] == 0


def test_turns_of_many_paths_at_once_are_each_path_alone():
    """turn_rads stacks every path: each one's turn is its own, whatever its neighbours (a path
    under a metre reads 0 in the middle of the batch too)."""
    from c2ftp_runtime.lane_paths import turn_rads
    paths = [quarter_circle(), np.array([[0.0, 0.0], [0.0, 0.4], [0.1, 0.6]]), quarter_circle(left=False)[::7],
             np.array([[5.0, 5.0], [5.0, 6.5]]), np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0]])]
    got = turn_rads(paths)
    alone = [turn_rads([p])[0] for p in paths]
    np.testing.assert_array_equal(got, alone)
    assert got[1] == 0.0 and got[3] == 0.0  # short / straight
    assert got[0] == pytest.approx(np.pi / 2, abs=1.2 / R) and got[4] == pytest.approx(np.pi / 2, abs=1e-9)
    assert turn_rads([]).shape == (0,)


def test_each_targets_paths_move_into_its_own_frame():
    """Three targets at different places and headings, each given the line ahead of it in the
    caller's frame: each path reads (0, d) in its own target's frame."""
    ids = np.array([3, 7, 11])
    origin = np.array([[10.0, 0.0], [-5.0, 40.0], [0.0, -20.0]])
    heads = np.radians([0.0, 90.0, 225.0])
    fwd = np.stack([np.cos(heads), np.sin(heads)], -1)
    d = np.array([0.0, 5.0, 30.0])
    given = {int(v): [o + d[:, None] * f] for v, o, f in zip(ids, origin, fwd)}
    given[99] = [np.zeros((2, 2))]  # not a target: ignored (and not checked)
    out = paths_in_frames(given, ids, origin, fwd)
    for ps in out:
        np.testing.assert_allclose(ps[0], np.stack([np.zeros(3), d], -1), atol=1e-12)
    assert paths_in_frames({7: given[7]}, ids, origin, fwd)[0] is None


def test_a_bad_path_among_many_is_named_by_its_target_and_index():
    ok = np.array([[0.0, 0.0], [0.0, 10.0]])
    with pytest.raises(InputError, match=r"lane_paths\[1\]\[1\]: a path whose points all coincide"):
        paths_per_target([[ok], [ok, np.ones((3, 2))], [ok]], 3)
    # a still path followed by one elsewhere: the jump between them is no movement of either
    with pytest.raises(InputError, match=r"lane_paths\[0\]\[0\]: a path whose points all coincide"):
        paths_per_target([[np.zeros((2, 2)), ok + 5.0]], 1)
    with pytest.raises(InputError, match=r"lane_paths\[2\]\[0\]: a path with non-finite points"):
        paths_per_target([[ok], None, [np.array([[0.0, np.inf], [1.0, 1.0]])]], 3)
    assert paths_per_target([None, [ok]], 2)[0] is None
    with pytest.raises(InputError, match=r"lane_paths\[0\]\[1\]: a path of shape None; expected a polyline"):
        paths_per_target([[ok, [[0.0, 0.0], [1.0]]]], 1)  # ragged rows: no array of numbers


def test_one_curving_path_among_straight_ones_fires_for_its_target_alone():
    """Rule 2 reads a target's sharpest path: [straight, curve] fires (both rolled out, in order),
    [straight] next to it does not."""
    traj = np.random.default_rng(2).normal(size=(3, 20, T_F, 2)).astype(np.float32)
    straight = np.array([[0.0, -5.0], [0.0, 100.0]])
    hist = np.concatenate([moving_hist(), moving_hist(), moving_hist()])
    mix = LanePathMix(share=0.1, accels_mps2=(0.0,))  # m = 2
    out, n, _ = mix_lane_paths(traj, hist, [[straight], [straight, quarter_circle()], None], mix, DT)
    assert n.tolist() == [0, 2, 0]
    np.testing.assert_array_equal(out[[0, 2]], traj[[0, 2]])
    want = [rollout(p, V, 0.0, T_F, DT) for p in (straight, quarter_circle())]
    np.testing.assert_allclose(out[1, 18:], np.array(want, np.float32), atol=1e-4)


# --- the geometry's parts, each against an answer computed another way --------------------------

def nearest_on(path, n=20001):
    """The polyline's point nearest the origin, by dense sampling (independent of _arc)."""
    seg = np.diff(path, axis=0)
    u = np.linspace(0.0, 1.0, n)[:, None, None]
    pts = (path[:-1][None] + u * seg[None]).reshape(-1, 2)
    return pts[np.argmin(np.hypot(pts[:, 0], pts[:, 1]))]


@pytest.mark.parametrize("path", [
    np.array([[3.0, -10.0], [3.0, 50.0]]),  # a lane 3 m to the right
    np.array([[-20.0, -20.0], [0.5, -20.0], [0.5, 40.0]]),  # nearest on the second segment
    np.array([[5.0, -10.0], [5.0, 10.0], [1.0, 1.0], [1.0, 30.0]]),  # a segment level with the target is farther
    np.array([[0.0, 5.0], [0.0, 40.0]]),  # begins ahead: its first point
    np.array([[-10.0, 3.0], [10.0, 3.0], [10.0, 40.0]]),  # crossing 3 m ahead: mid-segment, not the corner
])
def test_a_standing_rollout_sits_at_the_paths_nearest_point(path):
    got = rollout(path, 0.0, 0.0, 3, DT)
    np.testing.assert_allclose(got, np.repeat(nearest_on(path)[None], 3, 0), atol=1e-3)


def test_rollout_points_lie_at_their_arc_lengths_on_an_l_shaped_lane():
    path = np.array([[0.0, 0.0], [0.0, 10.0], [0.0, 10.0], [10.0, 10.0]])  # a repeated corner point
    got = rollout(path, 2.0, 0.0, 25, 1.0)  # s = 2, 4, .., 50 m; clamped at 20
    s = 2.0 * np.arange(1, 26)
    want = np.where(s[:, None] <= 10, np.stack([np.zeros(25), s], -1), np.stack([s - 10, np.full(25, 10.0)], -1))
    want[s > 20] = [10.0, 10.0]
    np.testing.assert_allclose(got, want, atol=1e-12)
    np.testing.assert_allclose(rollout(path[[0, 1, 3]], 2.0, 0.0, 25, 1.0), got, atol=1e-12)


def test_turns_of_short_and_long_paths_in_any_order():
    short = np.array([[0.0, 0.0], [0.0, 0.5]])
    straight = np.array([[0.0, 0.0], [0.0, 30.0]])
    got = turn_rads([short, quarter_circle(), short, straight, quarter_circle(left=False), short])
    # the quarter circles: pi / 2 less the two end chords' half angles (1 m chords on R = 20 m)
    np.testing.assert_allclose(got, [0.0, np.pi / 2 - 1 / R, 0.0, 0.0, np.pi / 2 - 1 / R, 0.0], atol=2e-3)
    # the end's heading from the first point, the only one a metre from the end: atan(0.5 / 1.5)
    hook = np.array([[0.0, 0.0], [0.0, 1.5], [0.5, 1.5]])
    assert turn_rads([hook])[0] == pytest.approx(np.arctan2(0.5, 1.5))
    # no point a metre from the start (one is from the end): no heading, last of several or alone
    back = np.array([[0.0, 0.0], [0.9, 0.0], [-0.5, 0.0]])
    np.testing.assert_allclose(turn_rads([straight, back]), [0.0, 0.0])
    assert turn_rads([back]).tolist() == [0.0]


def test_check_entries_names_a_one_point_path_among_good_ones():
    good = [np.array([[0.0, 0.0], [0.0, 10.0]])]
    with pytest.raises(InputError, match=r"t1\[0\]: a path of shape \[1, 2\]; expected a polyline \[P >= 2, 2\]"):
        check_entries([("t0", good), ("t1", [np.array([[1.0, 2.0]])])])
    with pytest.raises(InputError, match=r"x\[0\]: a path of shape \[1, 2\]"):
        check_paths([[[1.0, 2.0]]], "x")
    got = check_paths([[[0.0, 0.0], [1.0, 1.0]], [[2.0, 2.0], [3.0, 5.0]]], "y")
    assert [g.tolist() for g in got] == [[[0.0, 0.0], [1.0, 1.0]], [[2.0, 2.0], [3.0, 5.0]]]
    assert all(g.dtype == np.float64 for g in got)


def test_the_mix_keeps_round_k_share_rollouts_and_counts_are_integers():
    hist = np.stack([np.zeros(16), np.arange(-15, 1) * DT * V], -1)[None]
    paths = [[quarter_circle(), quarter_circle(left=False), quarter_circle(r=30.0)]]  # 12 rollouts on offer
    traj = np.zeros((1, 20, T_F, 2), np.float32)
    out, counts, kin = mix_lane_paths(traj, hist, paths, LanePathMix(), DT)
    assert counts.tolist() == [8] and counts.dtype == np.int64 and kin.dtype == np.int64
    assert not out[0, :12].any() and out[0, 12:].any()
    out2, counts2, _ = mix_lane_paths(traj[:, :2], hist, paths, LanePathMix(share=0.4), DT)  # round(0.8) = 1
    assert counts2.tolist() == [1] and not out2[0, 0].any()


def test_the_mix_reads_speed_at_the_given_sample_rate():
    # dt 0.1: 8 m/s over 10-step seconds; read over 5 steps it would be 4 m/s (below nothing, but
    # the rollouts start at the speed read): the first rollout goes 8 m/s along the circle
    hist = np.stack([np.zeros(31), np.arange(-30, 1) * 0.1 * V], -1)[None]
    traj = np.zeros((1, 20, 50, 2), np.float32)
    out, counts, _ = mix_lane_paths(traj, hist, [[quarter_circle()]], LanePathMix(accels_mps2=(0.0,)), 0.1)
    assert counts.tolist() == [1]
    np.testing.assert_allclose(out[0, -1, 9], on_circle(V * 1.0), atol=2e-3)


def test_paths_in_frames_for_several_targets_and_empty_entries():
    ids = np.array([7, 8])
    origin = np.array([[0.0, 0.0], [100.0, 0.0]])
    forward = np.array([[0.0, 1.0], [0.0, 1.0]])
    lanes = {7: [np.array([[0.0, 0.0], [0.0, 5.0]]), np.array([[1.0, 0.0], [1.0, 5.0]])],
             8: [np.array([[100.0, 0.0], [100.0, 9.0]])]}
    got = paths_in_frames(lanes, ids, origin, forward)
    assert len(got[0]) == 2 and len(got[1]) == 1
    np.testing.assert_allclose(got[1][0], [[0.0, 0.0], [0.0, 9.0]], atol=1e-12)  # target 8's own path
    assert paths_in_frames({7: [], 8: None}, ids, origin, forward) == [[], None]
    three = paths_in_frames({**lanes, 9: [np.array([[200.0, 0.0], [200.0, 4.0]])]}, np.array([7, 8, 9]),
                            np.array([[0.0, 0.0], [100.0, 0.0], [200.0, 0.0]]), np.array([[0.0, 1.0]] * 3))
    assert [len(x) for x in three] == [2, 1, 1]
    np.testing.assert_allclose(three[2][0], [[0.0, 0.0], [0.0, 4.0]], atol=1e-12)  # target 9's own


def test_lane_path_settings_bounds():
    LanePathMix(min_turn_rad=0.0, share=1.0)  # any curve, all of K
    for kw, msg in (({"min_turn_rad": float("inf")}, r"min_turn_rad inf; expected radians >= 0"),
                    ({"min_turn_rad": -0.1}, r"min_turn_rad -0\.1"),
                    ({"share": 1.5}, r"share 1\.5; expected a share of K in \(0, 1\]"),
                    ({"pull_away_mps2": (0.0,)}, r"pull_away_mps2 \[0\.0\]; expected accelerations > 0")):
        with pytest.raises(InputError, match=msg):
            LanePathMix(**kw)
