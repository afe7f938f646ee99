"""The CommonRoad reader on scenes written here: the even-odd point-in-polygon rule on
slanted and concave polygons, lanelet containment over the nearest centre line, lane
numbers across same- and opposite-direction neighbours, every field of a row, and each
error naming the file."""
from __future__ import annotations

import numpy as np
import pytest

from c2ftp.data.commonroad import _inside, lane_bounds, read_commonroad
from c2ftp.data.tracks import DataFormatError


def test_inside_even_odd_rule_on_a_triangle_and_a_concave_polygon():
    tri = np.array([(0.0, 0.0), (10.0, 0.0), (5.0, 10.0)])
    px = np.array([5.0, 7.0, 8.0, 1.0, 3.0, 5.0, 5.0, -5.0, -5.0])
    py = np.array([3.0, 5.0, 5.0, 5.0, 5.0, 11.0, -1.0, 0.0, 10.0])
    # at y = 5 the slanted edges are at x = 2.5 and 7.5; the last two level with vertices
    # (an edge counts its lower end only: half-open in y)
    assert _inside(px, py, tri).tolist() == [True, True, False, False, True, False, False, False, False]
    ell = np.array([(0.0, 0.0), (10.0, 0.0), (10.0, 2.0), (2.0, 2.0), (2.0, 6.0), (0.0, 6.0)])
    px = np.array([1.0, 5.0, 5.0, 1.0, 11.0])
    py = np.array([5.0, 1.0, 4.0, 7.0, 1.0])
    assert _inside(px, py, ell).tolist() == [True, True, False, False, False]  # (5, 4): in the notch
    u = np.array([(0.0, 0.0), (10.0, 0.0), (10.0, 6.0), (8.0, 6.0), (8.0, 2.0), (2.0, 2.0), (2.0, 6.0), (0.0, 6.0)])
    # (1, 4): three edges to its right (x = 2, 8, 10): inside; (5, 4): two, in the U's gap
    assert _inside(np.array([1.0, 5.0]), np.array([4.0, 4.0]), u).tolist() == [True, False]


def bound(points):
    return "".join(f"<point><x>{x}</x><y>{y}</y></point>" for x, y in points)


def lanelet(lid, left, right, adj_left=None, adj_right=None):
    adj = ""
    for side, a in (("Left", adj_left), ("Right", adj_right)):
        if a is not None:
            adj += f'<adjacent{side} ref="{a[0]}" drivingDir="{a[1]}"/>'
    return (f'<lanelet id="{lid}"><leftBound>{bound(left)}</leftBound><rightBound>{bound(right)}</rightBound>'
            f"{adj}</lanelet>")


def obstacle(oid, states, length=4.5, width=1.8):
    """states: (step, x, y, orientation or None); the first is the initial state."""
    def st(tag, step, x, y, ori):
        o = f"<orientation><exact>{ori}</exact></orientation>" if ori is not None else ""
        return (f"<{tag}><position><point><x>{x}</x><y>{y}</y></point></position>{o}"
                f"<time><exact>{step}</exact></time></{tag}>")
    shape = f"<shape><rectangle><length>{length}</length><width>{width}</width></rectangle></shape>" if length else ""
    first, rest = states[0], states[1:]
    traj = "".join(st("state", *s) for s in rest)
    return (f'<dynamicObstacle id="{oid}"><type>car</type>{shape}{st("initialState", *first)}'
            f"<trajectory>{traj}</trajectory></dynamicObstacle>")


def three_lanes():
    """Along +x: A (leftmost, y 4..14, 10 m wide) and B (y 0..4) in one direction; C (y -4..0)
    oncoming (-x). Two-point bounds (the least a bound may have)."""
    a = lanelet(1, [(0, 14), (100, 14)], [(0, 4), (100, 4)], adj_right=(2, "same"))
    b = lanelet(2, [(0, 4), (100, 4)], [(0, 0), (100, 0)], adj_left=(1, "same"), adj_right=(3, "opposite"))
    c = lanelet(3, [(100, -4), (0, -4)], [(100, 0), (0, 0)], adj_left=(2, "opposite"))
    return a + b + c


def write_scene(path, body, attrs='timeStepSize="0.04" benchmarkID="TEST-1"'):
    path.write_text(f'<?xml version="1.0"?><commonRoad {attrs}>{body}</commonRoad>')
    return path


def test_rows_take_the_containing_lanelet_over_the_nearest_centre_line(tmp_path):
    """Vehicle 7 at y 4.5 is inside A (lane 1) but 2.5 m from B's centre line and 4.5 m from
    A's; vehicle 8 in B is lane 2 (one same-direction hop from A); vehicle 9 oncoming in C:
    an opposite neighbour is no hop, lane 1, heading pi."""
    body = three_lanes()
    body += obstacle(7, [(0, 10.0, 4.5, 0.0), (1, 11.0, 4.5, 0.0)])
    body += obstacle(8, [(0, 20.0, 2.0, None), (1, 21.0, 2.0, None)], length=5.0, width=2.0)
    body += obstacle(9, [(0, 50.0, -2.0, np.pi), (1, 49.0, -2.0, np.pi)], length=None)
    body += obstacle(10, [(0, 90.0, 5.2, 0.0)])  # in A, 3.2 m from B's centre line, 3.8 from A's
    t = read_commonroad(write_scene(tmp_path / "scene.xml", body))
    assert t.vehicle_id.tolist() == [7, 7, 8, 8, 9, 9, 10] and t.vehicle_id.dtype == np.int64
    assert t.lane.tolist() == [1, 1, 2, 2, 1, 1, 1] and t.lane.dtype == np.int64
    assert t.heading_rad[:4] == pytest.approx([0.0] * 4, abs=1e-9)
    assert np.abs(t.heading_rad[4:6]) == pytest.approx([np.pi] * 2)
    assert t.recording.tolist() == ["TEST-1"] * 7
    assert t.t_s.tolist() == pytest.approx([0.0, 0.04] * 3 + [0.0])
    assert t.x_m.tolist() == [10.0, 11.0, 20.0, 21.0, 50.0, 49.0, 90.0]
    assert t.y_m.tolist() == [4.5, 4.5, 2.0, 2.0, -2.0, -2.0, 5.2]
    assert t.length_m[:4].tolist() == [4.5, 4.5, 5.0, 5.0] and t.width_m[:4].tolist() == [1.8, 1.8, 2.0, 2.0]
    assert np.isnan(t.length_m[4:6]).all() and np.isnan(t.width_m[4:6]).all()  # no rectangle


def test_a_row_in_no_lanelet_takes_the_nearest_centre_line_and_rows_come_sorted(tmp_path):
    body = three_lanes() + obstacle(5, [(3, 30.0, 15.0, None), (1, 28.0, 15.5, None), (2, 29.0, 15.2, None)])
    t = read_commonroad(write_scene(tmp_path / "scene.xml", body, attrs=""))
    assert t.lane.tolist() == [1, 1, 1]  # 1 m above A, the nearest centre line is A's
    assert t.t_s.tolist() == pytest.approx([0.1, 0.2, 0.3])  # timeStepSize defaults to 0.1 s
    assert t.x_m.tolist() == [28.0, 29.0, 30.0]
    assert t.recording.tolist() == ["scene"] * 3  # no benchmarkID: the file's stem


def test_lane_bounds_of_the_named_scene(tmp_path):
    p = write_scene(tmp_path / "scene.xml", three_lanes() + obstacle(5, [(0, 1.0, 1.0, None)]), attrs="")
    b = lane_bounds([p], "scene")
    assert len(b) == 6 and b[0].tolist() == [[0.0, 14.0], [100.0, 14.0]] and b[1].tolist() == [[0.0, 4.0], [100.0, 4.0]]
    assert lane_bounds([p], "other") == []


@pytest.mark.parametrize("body,match", [
    (lanelet(1, [(0, 4)], [(0, 0), (9, 0)]), r"a lanelet bound has 1 points; expected >= 2"),
    (lanelet(1, [(0, 4), (9, 4)], [(0, 0)]), r"a lanelet bound has 1 points; expected >= 2"),
    (obstacle(5, [(0, 1.0, 1.0, None)]), r"no <lanelet> elements: expected a CommonRoad scene"),
    (three_lanes(), r"no dynamic obstacles with states"),
    (three_lanes() + obstacle(5, [(0, 1.0, 1.0, None)]).replace("<time><exact>0</exact></time>", ""),
     r"obstacle 5: a state without an exact position point and time step"),
])
def test_bad_scenes_are_refused_naming_the_file(tmp_path, body, match):
    with pytest.raises(DataFormatError, match=r"bad\.xml: " + match):
        read_commonroad(write_scene(tmp_path / "bad.xml", body))


def test_not_a_commonroad_file_is_refused_naming_the_file(tmp_path):
    p = tmp_path / "x.xml"
    p.write_text("<osm></osm>")
    with pytest.raises(DataFormatError, match=r"x\.xml: root element <osm>; expected <commonRoad>"):
        read_commonroad(p)
    p.write_text("<commonRoad>\n<lanelet>")
    with pytest.raises(DataFormatError, match=r"x\.xml: line 2: not valid XML"):
        read_commonroad(p)


def test_centre_line_segments_drop_repeated_points_and_keep_short_ones():
    from c2ftp.data.commonroad import _centre_tangents
    ll = {"left": np.array([(0.0, 2.0), (0.5, 2.0), (0.5, 2.0), (20.0, 4.0)]),
          "right": np.array([(0.0, 0.0), (0.5, 0.0), (0.5, 0.0), (20.0, 0.0)])}
    starts, dirs, lengths = _centre_tangents(ll)
    assert starts.tolist() == [[0.0, 1.0], [0.5, 1.0]]  # the centre line: the bounds' mean
    assert lengths == pytest.approx([0.5, np.hypot(19.5, 1.0)])
    assert dirs[0].tolist() == [1.0, 0.0] and dirs[1] == pytest.approx(np.array([19.5, 1.0]) / np.hypot(19.5, 1.0))


def test_point_at_arc_length_along_a_bent_polyline_clipped_to_its_ends():
    from c2ftp.data.commonroad import _point_at
    starts = np.array([(0.0, 0.0), (10.0, 0.0)])
    dirs = np.array([(1.0, 0.0), (0.0, 1.0)])
    lengths = np.array([10.0, 10.0])  # (0, 0) -> (10, 0) -> (10, 10)
    s = np.array([0.5, 5.0, 10.0, 15.0, 20.0, -3.0, 25.0])
    want = [(0.5, 0.0), (5.0, 0.0), (10.0, 0.0), (10.0, 5.0), (10.0, 10.0), (0.0, 0.0), (10.0, 10.0)]
    assert _point_at(starts, dirs, lengths, s).tolist() == pytest.approx(np.array(want))


def test_heading_on_an_arc_is_the_tangent_and_is_cut_at_the_lanelet_ends():
    """A quarter circle of radius 50 m in 1-degree segments: near its middle (45.5 deg) the
    30 m chord is parallel to the tangent (135.5 deg); at its start the chord runs from the start to 15 m on."""
    from c2ftp.data.commonroad import _nearest_on
    a = np.radians(np.arange(0, 91))
    c = np.stack([50 * np.cos(a), 50 * np.sin(a)], axis=1)
    seg = np.diff(c, axis=0)
    n = np.linalg.norm(seg, axis=1)
    starts, dirs = c[:-1], seg / n[:, None]
    b = np.radians(45.5)  # mid-segment, 1 m outside the arc
    mid = 51 * np.array([np.cos(b), np.sin(b)])
    dist, d = _nearest_on(np.array([mid[0], c[0, 0]]), np.array([mid[1], c[0, 1]]), starts, dirs, n)
    assert dist[0] == pytest.approx(1.0, abs=0.005) and dist[1] == pytest.approx(0.0, abs=1e-9)
    assert np.degrees(np.arctan2(d[0, 1], d[0, 0])) == pytest.approx(135.5, abs=0.02)
    # at the start: the chord from s = 0 to s = 15 m (15 / 50 rad of arc): half of it, 4.3 deg
    assert np.degrees(np.arctan2(d[1, 1], d[1, 0])) == pytest.approx(90 + np.degrees(15 / 50 / 2), abs=0.05)


def test_overlapping_lanelets_are_told_apart_by_the_vehicles_orientation(tmp_path):
    """P (+x, lane 2: right of Q) and M (-x, lane 1) cover the same strip y 0..4: a row
    oriented east takes P, one oriented west M, one without an orientation the first
    lanelet in the file. A degenerate lanelet (one point) first in the file is skipped; a
    row outside every lanelet takes the nearest centre line's lane and heading (R, north)."""
    deg = lanelet(9, [(500, 500), (500, 500)], [(500, 500), (500, 500)])
    q = lanelet(1, [(0, 8), (100, 8)], [(0, 4), (100, 4)], adj_right=(2, "same"))
    p = lanelet(2, [(0, 4), (100, 4)], [(0, 0), (100, 0)], adj_left=(1, "same"))
    m = lanelet(3, [(100, 0), (0, 0)], [(100, 4), (0, 4)])
    r = lanelet(4, [(196, 0), (196, 100)], [(200, 0), (200, 100)])  # northbound, x 196..200
    body = deg + p + m + q + r
    body += obstacle(1, [(0, 50.0, 2.0, 0.1)]) + obstacle(2, [(0, 50.0, 2.0, np.pi - 0.1)])
    body += obstacle(3, [(0, 50.0, 2.0, None)]) + obstacle(4, [(0, 210.0, 50.0, None)])
    t = read_commonroad(write_scene(tmp_path / "s.xml", body))
    assert t.lane.tolist() == [2, 1, 2, 1]
    assert t.heading_rad[0] == pytest.approx(0.0) and abs(t.heading_rad[1]) == pytest.approx(np.pi)
    assert t.heading_rad[2] == pytest.approx(0.0) and t.heading_rad[3] == pytest.approx(np.pi / 2)


def test_lane_numbers_chains_missing_references_cycles_and_late_links():
    from c2ftp.data.commonroad import _lane_numbers

    def ll(left=None, right=None, succ=(), pred=()):
        return {"adj_left": left, "adj_right": right, "succ": list(succ), "pred": list(pred)}
    # an unlinked lanelet first; three lanes 2 | 3 | 4 (lane 3 for the rightmost), the
    # leftmost's left reference to a lanelet the map lacks
    lanelets = {1: ll(), 2: ll(left=99, right=3), 3: ll(left=2, right=4), 4: ll(left=3)}
    assert _lane_numbers(lanelets) == {1: 1, 2: 1, 3: 2, 4: 3}
    # adjacency in a cycle (a map error) ends after one round
    assert _lane_numbers({1: ll(left=2, right=2), 2: ll(left=1, right=1)}) == {1: 2, 2: 2}
    assert _lane_numbers({1: ll(left=2), 2: ll(left=3), 3: ll(left=2)})[1] == 3  # a cycle past the start
    # 5 takes its number from 6, which takes it from 2 (lane 2) only on the second pass
    lanelets = {1: ll(right=2), 2: ll(left=1, succ=[6]), 5: ll(pred=[6]), 6: ll(pred=[2])}
    assert _lane_numbers(lanelets) == {1: 1, 2: 2, 5: 2, 6: 2}


def test_an_unreadable_path_is_refused_naming_it(tmp_path):
    d = tmp_path / "scene.xml"
    d.mkdir()  # a directory where a file was expected
    with pytest.raises(DataFormatError, match=r"scene\.xml: cannot read: "):
        read_commonroad(d)


def test_crossing_lanelets_are_scored_by_the_cosine_not_by_chord_length(tmp_path):
    """P (+x, 10 m long, lane 2 right of Q) crosses M (60 deg, 60 m long, lane 1) at (5, 2): a
    row oriented 50 deg takes M (cos 10 deg against cos 50 deg), one oriented 20 deg takes P,
    however much longer M's heading chord is than P's."""
    q = lanelet(1, [(0, 8), (10, 8)], [(0, 4), (10, 4)], adj_right=(2, "same"))
    p = lanelet(2, [(0, 4), (10, 4)], [(0, 0), (10, 0)], adj_left=(1, "same"))
    u, n = np.array([0.5, np.sqrt(3) / 2]), np.array([-np.sqrt(3) / 2, 0.5])  # along M, to its left
    c0, c1 = np.array([5.0, 2.0]) - 20 * u, np.array([5.0, 2.0]) + 40 * u
    m = lanelet(3, [tuple(c0 + 2 * n), tuple(c1 + 2 * n)], [tuple(c0 - 2 * n), tuple(c1 - 2 * n)])
    body = q + p + m + obstacle(1, [(0, 5.0, 2.0, np.radians(50))]) + obstacle(2, [(0, 5.0, 2.0, np.radians(20))])
    t = read_commonroad(write_scene(tmp_path / "x.xml", body))
    assert t.lane.tolist() == [1, 2]
    assert np.degrees(t.heading_rad).tolist() == pytest.approx([60.0, 0.0], abs=1e-6)


def test_an_obstacle_without_an_initial_state_keeps_its_trajectory(tmp_path):
    ob = obstacle(5, [(0, 10.0, 2.0, None), (1, 11.0, 2.0, None), (2, 12.0, 2.0, None)])
    start, end = ob.index("<initialState>"), ob.index("</initialState>") + len("</initialState>")
    t = read_commonroad(write_scene(tmp_path / "s.xml", three_lanes() + ob[:start] + ob[end:]))
    assert t.x_m.tolist() == [11.0, 12.0] and t.vehicle_id.tolist() == [5, 5]


def junction():
    """Lanelet 1 along +x (x 0..50, y -2..2); successors 2 (straight on, x 50..150) and 3 (a left
    quarter circle of centre-line radius 30 m about (50, 30)); lanelet 4 oncoming, beside 1."""
    a = np.linspace(-np.pi / 2, 0.0, 60)
    arc = lambda r: np.stack([50 + r * np.cos(a), 30 + r * np.sin(a)], -1)  # noqa: E731
    body = lanelet(1, [(0, 2), (50, 2)], [(0, -2), (50, -2)])
    body = body.replace("</lanelet>", '<successor ref="2"/><successor ref="3"/></lanelet>')
    body += lanelet(2, [(50, 2), (150, 2)], [(50, -2), (150, -2)])
    body += lanelet(3, arc(28.0).tolist(), arc(32.0).tolist())
    body += lanelet(4, [(50, 6), (0, 6)], [(50, 2), (0, 2)])
    return body


def test_lane_map_paths_follow_every_successor_from_the_vehicles_projection(tmp_path):
    """A car in lanelet 1 at (10, 0.5) heading +x: two paths from its projection (10, 0), one
    straight on to 80 m, one along the quarter circle (its centre line at radius 30) to its end;
    heading against lanelet 1 (and off lanelet 4's direction) or outside every lanelet: none."""
    from c2ftp.data.commonroad import lane_map
    f = write_scene(tmp_path / "j.xml", junction() + obstacle(1, [(0, 10.0, 0.5, 0.0), (1, 10.4, 0.5, 0.0)]))
    lm = lane_map([f], "TEST-1")
    paths = lm.paths(10.0, 0.5, 0.0)
    assert len(paths) == 2
    for p in paths:
        np.testing.assert_allclose(p[0], [10.0, 0.0])
    straight, left = paths
    assert np.hypot(*np.diff(straight, axis=0).T).sum() == pytest.approx(140.0)  # 40 m + lanelet 2's 100
    np.testing.assert_allclose(np.hypot(left[2:, 0] - 50, left[2:, 1] - 30), 30.0, atol=1e-9)
    np.testing.assert_allclose(left[-1], [80.0, 30.0], atol=1e-9)  # the quarter circle's end
    assert lm.lanelet_of(10.0, 0.5, 0.0) == 1 and lm.lanelet_of(10.0, 4.0, np.pi) == 4
    assert lm.paths(10.0, 0.5, np.pi) == [] and lm.paths(10.0, 40.0, 0.0) == []
    assert lane_map([f], "no such scene") is None


def test_lane_map_finds_many_vehicles_lanes_at_once_as_one_by_one():
    """LaneMap.paths_many (one lanelet pass for all) gives each vehicle exactly its paths alone,
    on a real MONA scene's vehicles at one time, a point outside every lanelet among them."""
    import numpy as np

    from c2ftp.data.commonroad import lane_map, read_commonroad
    from tests.conftest import SHARED, need
    f = need(SHARED / "data" / "mona" / "east") / "C-DEU_MONAEast-2_1200_T-1279.xml"
    t = read_commonroad(f)
    lm = lane_map([f], str(t.recording[0]))
    now = np.flatnonzero(np.abs(t.t_s - 8.0) < 1e-6)
    x, y, h = (np.append(v[now], extra) for v, extra in ((t.x_m, 1e6), (t.y_m, 1e6), (t.heading_rad, 0.0)))
    many = lm.paths_many(x, y, h)
    assert len(many) == x.size and many[-1] == [] and sum(bool(p) for p in many) >= 0.9 * now.size
    for i in range(x.size):
        alone = lm.paths(float(x[i]), float(y[i]), float(h[i]))
        assert len(alone) == len(many[i]) and all(np.array_equal(a, b) for a, b in zip(alone, many[i]))
