"""c2ftp.data.lanelet2: a Lanelet2 map built by hand (an approach lane forking straight on and
into a left quarter circle of radius 20 m) read as LaneMap's lanelets, by its numbered rule."""
from __future__ import annotations

import numpy as np
import pytest

from c2ftp.data.lanelet2 import lanelet2_map, read_lanelet2
from c2ftp.data.tracks import DataFormatError
from c2ftp_runtime.lane_paths import turn_rads

R, HALF = 20.0, 1.75


class Osm:
    """Nodes, ways and relations written as an .osm_xy file."""

    def __init__(self):
        self.nodes, self.ways, self.rels, self._id = [], [], [], 100

    def node(self, x, y, attrs=True):
        self._id += 1
        self.nodes.append((self._id, float(x), float(y), attrs))
        return self._id

    def way(self, refs):
        self._id += 1
        self.ways.append((self._id, list(refs)))
        return self._id

    def lanelet(self, left, right, subtype="road", lid=None):
        lid = lid or self._id + 1
        self._id = max(self._id, lid)
        self.rels.append((lid, left, right, subtype))
        return lid

    def write(self, path):
        out = ['<?xml version="1.0"?>', '<osm version="0.6">']
        for i, x, y, attrs in self.nodes:
            if attrs == "tags":
                out.append(f'<node id="{i}"><tag k="local_x" v="{x}"/><tag k="local_y" v="{y}"/></node>')
            elif attrs:
                out.append(f'<node id="{i}" x="{x}" y="{y}"/>')
            else:
                out.append(f'<node id="{i}" lat="{x * 1e-5}" lon="{y * 1e-5}"/>')
        for i, refs in self.ways:
            out.append(f'<way id="{i}">' + "".join(f'<nd ref="{r}"/>' for r in refs) + "</way>")
        for lid, left, right, sub in self.rels:
            members = (f'<member type="way" role="left" ref="{left}"/>' if left else "") + \
                      (f'<member type="way" role="right" ref="{right}"/>' if right else "")
            out.append(f'<relation id="{lid}">{members}<tag k="type" v="lanelet"/><tag k="subtype" v="{sub}"/></relation>')
        out.append('<relation id="9999"><tag k="type" v="regulatory_element"/></relation>')
        out.append("</osm>")
        path.write_text("\n".join(out))
        return path


def junction(tmp_path, local_tags=False):
    """Approach A (y 0..50 heading +y), B straight on (y 50..100; its right bound stored
    reversed, 3 nodes against the left's 11), C a left quarter circle about (-20, 50)."""
    o = Osm()
    attrs = "tags" if local_tags else True
    al = [o.node(-HALF, y, attrs) for y in np.linspace(0, 50, 6)]
    ar = [o.node(HALF, y, attrs) for y in (0.0, 25.0, 50.0)]
    bl = [al[-1]] + [o.node(-HALF, y, attrs) for y in np.linspace(55, 100, 10)]
    br = [ar[-1], o.node(HALF, 75, attrs), o.node(HALF, 100, attrs)]
    th = np.linspace(0, np.pi / 2, 12)[1:]
    cl = [al[-1]] + [o.node(-R + (R - HALF) * np.cos(t), 50 + (R - HALF) * np.sin(t), attrs) for t in th]
    cr = [ar[-1]] + [o.node(-R + (R + HALF) * np.cos(t), 50 + (R + HALF) * np.sin(t), attrs) for t in th]
    a = o.lanelet(o.way(al), o.way(ar), lid=1)
    b = o.lanelet(o.way(bl), o.way(br[::-1]), lid=2)
    c = o.lanelet(o.way(cl), o.way(cr), lid=3)
    cross = o.lanelet(o.way(al[:2]), o.way(ar[:2]), subtype="crosswalk", lid=4)
    return o, (a, b, c, cross)


def test_a_junction_reads_as_lanelets_with_their_successors_and_directions(tmp_path):
    o, (a, b, c, cross) = junction(tmp_path)
    ll = read_lanelet2(o.write(tmp_path / "map.osm_xy"))
    assert sorted(ll) == [a, b, c] and cross not in ll  # rule 2: the crosswalk is not a lane
    assert ll[a]["succ"] == [b, c] and ll[b]["pred"] == [a] and ll[c]["pred"] == [a] and ll[b]["succ"] == []
    for lid in (a, b, c):  # rule 4: paired
        assert ll[lid]["left"].shape == ll[lid]["right"].shape
        assert np.allclose(np.hypot(*(ll[lid]["left"] - ll[lid]["right"]).T), 2 * HALF, atol=0.25)
    assert ll[b]["right"][0].tolist() == [HALF, 50.0] and ll[b]["right"][-1].tolist() == [HALF, 100.0]  # rule 3
    o2 = Osm()  # both bounds stored against travel: the left one's side decides the direction (rule 3)
    left = [o2.node(-HALF, y) for y in (30.0, 15.0, 0.0)]
    right = [o2.node(HALF, y) for y in (30.0, 0.0)]
    o2.lanelet(o2.way(left), o2.way(right), lid=7)
    back = read_lanelet2(o2.write(tmp_path / "back.osm"))[7]
    assert back["left"][0].tolist() == [-HALF, 0.0] and back["right"][-1].tolist() == [HALF, 30.0]
    o3 = Osm()  # rule 5 needs both bounds to join: a lanelet sharing only the left end point does not follow
    pl, pr = [o3.node(-HALF, 0), o3.node(-HALF, 10)], [o3.node(HALF, 0), o3.node(HALF, 10)]
    o3.lanelet(o3.way(pl), o3.way(pr), lid=1)
    o3.lanelet(o3.way([pl[-1], o3.node(-HALF, 20)]), o3.way([o3.node(HALF + 3, 10), o3.node(HALF + 3, 20)]), lid=2)
    assert read_lanelet2(o3.write(tmp_path / "wide.osm"))[1]["succ"] == []
    tags = read_lanelet2(junction(tmp_path, local_tags=True)[0].write(tmp_path / "tags.osm"))  # rule 1's tags
    assert all(np.array_equal(tags[k]["left"], ll[k]["left"]) for k in ll)


def test_lane_paths_from_the_approach_fork_straight_on_and_into_the_turn(tmp_path):
    o, (a, b, c, _) = junction(tmp_path)
    lanes = lanelet2_map(o.write(tmp_path / "map.osm_xy"))
    paths = lanes.paths(0.3, 10.0, np.pi / 2)
    assert len(paths) == 2
    turn = turn_rads(paths)
    # the turn's last chord is its drawn arc's last of 11 segments: pi/2 - (pi/2 / 11) / 2
    assert turn[0] < 0.02 and turn[1] == pytest.approx(np.pi / 2 - np.pi / 44, abs=0.01)
    assert np.hypot(*(paths[0][0] - [0.0, 10.0])) < 1e-9  # from the vehicle's projection on the centre line
    assert paths[1][-1] == pytest.approx([-R, 50 + R], abs=1e-6)  # the turn's end
    on_c = (-R + R * np.cos(np.pi / 4), 50 + R * np.sin(np.pi / 4))
    assert lanes.lanelet_of(*on_c, 3 * np.pi / 4) == c
    assert lanes.lanelet_of(*on_c, -np.pi / 4) is None  # against its direction
    assert lanes.lanelet_of(0.0, 75.0, np.pi / 2) == b


def test_bad_maps_are_refused_naming_what_was_expected(tmp_path):
    o = Osm()
    n = [o.node(0, y, attrs=False) for y in (0.0, 10.0)]
    m = [o.node(3.5, y) for y in (0.0, 10.0)]
    o.lanelet(o.way(n), o.way(m), lid=1)
    with pytest.raises(DataFormatError, match=r"node 101 has no metric coordinates .* expected x / y attributes"):
        read_lanelet2(o.write(tmp_path / "latlon.osm"))
    o = Osm()
    o.lanelet(o.way([o.node(0, 0), o.node(0, 9)]), None, lid=1)
    with pytest.raises(DataFormatError, match=r"lanelet 1 has way members \['left'\]; expected a left and a right"):
        read_lanelet2(o.write(tmp_path / "oneside.osm"))
    (tmp_path / "empty.osm").write_text('<osm version="0.6"><node id="1" x="0" y="0"/></osm>')
    with pytest.raises(DataFormatError, match="no relation tagged type=lanelet"):
        read_lanelet2(tmp_path / "empty.osm")
    (tmp_path / "broken.osm").write_text("<osm")
    with pytest.raises(DataFormatError, match="not a readable OSM XML file"):
        read_lanelet2(tmp_path / "broken.osm")


def test_the_predictor_looks_the_lanes_up_from_its_own_frames(tmp_path):
    """predict_tracks(lane_paths=lanes.for_targets): vehicle 1 drives up the approach at 8 m/s
    (no tracker heading: the featurizer's direction of motion), vehicle 2 stands off the road;
    the map is asked at each target's origin and direction, 1's paths fork as from its own
    position, 2 gets none, and 1's samples follow them."""
    from c2ftp_runtime import DEFAULT_BUNDLE, Predictor
    o, _ = junction(tmp_path)
    lanes = lanelet2_map(o.write(tmp_path / "map.osm_xy"))
    t = np.round(np.arange(0.0, 3.01, 0.1), 2)
    rows = [(1, ti, 0.2, 5.0 + 8.0 * ti) for ti in t] + [(2, ti, 40.0, 3.0 * ti) for ti in t]
    vid, ts, xs, ys = (np.array(c) for c in zip(*rows))
    seen = {}

    def spy(ids, origin_xy, forward_xy):
        seen.update(lanes.for_targets(ids, origin_xy, forward_xy))
        return seen
    tp = Predictor(DEFAULT_BUNDLE, steps=1, threads=1).predict_tracks(vid.astype(int), ts, xs, ys, lane_paths=spy)
    assert sorted(seen) == [1, 2] and seen[2] == []
    want = lanes.paths(0.2, 5.0 + 8.0 * 3.0, np.pi / 2)
    assert len(seen[1]) == 2 and all(np.allclose(a, b, atol=1e-6) for a, b in zip(seen[1], want))
    counts = dict(zip(tp.vehicle_ids.tolist(), tp.prediction.lane_path_samples.tolist()))
    assert counts[1] > 0 and counts[2] == 0


def test_c2ftp_predict_with_a_lanelet2_map_says_where_each_targets_samples_came_from(tmp_path, capsys):
    """`c2ftp predict --input tracks.csv --lanelet2 MAP`: vehicle 1 drives up the approach towards
    the fork, vehicle 2 stands off the road; with the map 1's last samples follow its lanes (the
    JSON says how many), without it none do; prepared samples with a map are refused."""
    import json

    from c2ftp.cli import main
    o, _ = junction(tmp_path)
    osm = o.write(tmp_path / "map.osm_xy")
    t = np.round(np.arange(0.0, 3.01, 0.1), 2)
    rows = [(1, ti, 0.2, 5.0 + 8.0 * ti) for ti in t] + [(2, ti, 40.0, 0.0) for ti in t]
    (tmp_path / "tracks.csv").write_text("vehicle_id,t_s,x_m,y_m\n" + "".join(f"{v},{ti},{x},{y}\n" for v, ti, x, y in rows))
    got = {}
    for name, extra in (("map", ["--lanelet2", str(osm)]), ("none", [])):
        out = tmp_path / f"{name}.json"
        assert main(["predict", "--input", str(tmp_path / "tracks.csv"), "--out", str(out), "--steps", "1",
                     "--threads", "1", *extra]) == 0
        got[name] = {d["target"]: d for d in json.loads(out.read_text())["targets"]}
    assert got["map"][1]["lane_path_samples"] == 8 and got["map"][2]["lane_path_samples"] == 0
    assert got["none"][1]["lane_path_samples"] == 0 and got["none"][2]["lane_path_samples"] == 0
    assert got["map"][1]["trajectories_m"][:12] == got["none"][1]["trajectories_m"][:12]  # the model's, untouched
    assert got["map"][2] == got["none"][2]
    assert all("kinematic_samples" in d for d in got["map"].values())
    npz = tmp_path / "s.npz"
    np.savez(npz, hist=np.zeros((1, 16, 2), np.float32), nbrs=np.zeros((1, 39, 16, 2), np.float32),
             nbrs_mask=np.zeros((1, 39), bool))
    capsys.readouterr()
    assert main(["predict", "--input", str(npz), "--out", str(tmp_path / "x.json"), "--lanelet2", str(osm)]) == 2
    assert "prepared samples with lane paths from a map; expected a track .csv" in capsys.readouterr().err
    assert main(["predict", "--input", str(tmp_path / "tracks.csv"), "--out", str(tmp_path / "y.json"),
                 "--lanelet2", str(tmp_path / "nowhere.osm")]) == 2
