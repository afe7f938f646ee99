"""Lanelet2 maps (OSM XML with metric node coordinates, e.g. the INTERACTION dataset's
``.osm_xy`` files) as the lanelets c2ftp.data.commonroad.LaneMap reads, so that a scene with
such a map gets the runtime's lane paths (c2ftp_runtime/lane_paths.py) by the same rule.

1. Nodes: metres from the node's ``x`` / ``y`` attributes, else its ``local_x`` / ``local_y``
   tags. A node with only ``lat`` / ``lon`` is refused: the projection is the map's, not ours.
2. Lanelets: relations tagged ``type=lanelet`` with one ``left`` and one ``right`` way member,
   except those for people (``subtype`` crosswalk, walkway, stairs).
3. Direction: the left bound as stored sets it; the right bound is reversed where that pairs
   the ends closer (Lanelet2 stores bounds in either orientation); where the right bound then
   lies left of travel, both are reversed (the left bound is on the left by definition).
4. Both bounds are resampled to one number of points (the larger of their counts) at equal
   shares of their arc length, paired point by point as CommonRoad's bounds are (the centre
   line is their mean).
5. Successors: lanelet B follows A where both of A's bounds end within JOIN_M of where B's
   begin (Lanelet2 keeps no successor list: connected lanelets share their end points).
"""
from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

from .commonroad import LaneMap
from .tracks import DataFormatError

JOIN_M = 0.2  # rule 5
PEOPLE = ("crosswalk", "walkway", "stairs")  # rule 2


def _tags(elem) -> dict:
    return {t.get("k"): t.get("v") for t in elem.findall("tag")}


def _node_xy(node, path) -> tuple[float, float]:
    """Rule 1."""
    if node.get("x") is not None and node.get("y") is not None:
        return float(node.get("x")), float(node.get("y"))
    t = _tags(node)
    if "local_x" in t and "local_y" in t:
        return float(t["local_x"]), float(t["local_y"])
    raise DataFormatError(f"{path}: node {node.get('id')} has no metric coordinates (attributes {sorted(node.keys())}); "
                          "expected x / y attributes or local_x / local_y tags (a lat / lon map needs its own "
                          "projection first, e.g. INTERACTION's .osm_xy files)")


def _resample(p: np.ndarray, n: int) -> np.ndarray:
    """Rule 4: n points at equal shares of a polyline's arc length."""
    cum = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(p, axis=0).T))])
    at = np.linspace(0.0, cum[-1], n)
    return np.stack([np.interp(at, cum, p[:, 0]), np.interp(at, cum, p[:, 1])], -1)


def _oriented(left: np.ndarray, right: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Rules 3 and 4: the bounds pointing the same way, the left one on the left, paired."""
    same = np.hypot(*(right[0] - left[0])) + np.hypot(*(right[-1] - left[-1]))
    crossed = np.hypot(*(right[-1] - left[0])) + np.hypot(*(right[0] - left[-1]))
    if crossed < same:
        right = right[::-1]
    n = max(len(left), len(right))
    left, right = _resample(left, n), _resample(right, n)
    d = (left[-1] + right[-1]) / 2 - (left[0] + right[0]) / 2  # travel
    side = d[0] * (right - left)[:, 1] - d[1] * (right - left)[:, 0]  # > 0: the right bound on the left
    if np.mean(side) > 0:
        left, right = left[::-1], right[::-1]
    return left, right


def read_lanelet2(path) -> dict:
    """A Lanelet2 OSM file -> {lanelet id: {"left", "right" [P, 2] paired, "succ", "pred",
    "adj_left", "adj_right"}} (LaneMap's input; rules 1-5)."""
    path = Path(path)
    try:
        root = ET.parse(path).getroot()
    except (ET.ParseError, OSError) as e:
        raise DataFormatError(f"{path}: not a readable OSM XML file ({e}); expected a Lanelet2 map") from None
    nodes = {n.get("id"): n for n in root.findall("node")}
    ways = {w.get("id"): [nd.get("ref") for nd in w.findall("nd")] for w in root.findall("way")}
    xy: dict = {}

    def bound(way_id, lid):
        if way_id not in ways:
            raise DataFormatError(f"{path}: lanelet {lid} refers to way {way_id}, which the file does not hold")
        pts = []
        for ref in ways[way_id]:
            if ref not in xy:
                if ref not in nodes:
                    raise DataFormatError(f"{path}: way {way_id} refers to node {ref}, which the file does not hold")
                xy[ref] = _node_xy(nodes[ref], path)
            pts.append(xy[ref])
        if len(pts) < 2:
            raise DataFormatError(f"{path}: way {way_id} (lanelet {lid}) has {len(pts)} nodes; expected >= 2")
        return np.array(pts, dtype=np.float64)

    lanelets = {}
    for rel in root.findall("relation"):
        t = _tags(rel)
        if t.get("type") != "lanelet" or t.get("subtype") in PEOPLE:
            continue
        lid = int(rel.get("id"))
        roles = {m.get("role"): m.get("ref") for m in rel.findall("member") if m.get("type") == "way"}
        if "left" not in roles or "right" not in roles:
            raise DataFormatError(f"{path}: lanelet {lid} has way members {sorted(roles)}; expected a left and a right")
        left, right = _oriented(bound(roles["left"], lid), bound(roles["right"], lid))
        lanelets[lid] = {"left": left, "right": right, "succ": [], "pred": [], "adj_left": None, "adj_right": None}
    if not lanelets:
        raise DataFormatError(f"{path}: no relation tagged type=lanelet; expected a Lanelet2 map")
    ids = list(lanelets)
    ends = np.array([np.r_[lanelets[i]["left"][-1], lanelets[i]["right"][-1]] for i in ids])
    starts = np.array([np.r_[lanelets[i]["left"][0], lanelets[i]["right"][0]] for i in ids])
    gap_l = np.hypot(ends[:, None, 0] - starts[None, :, 0], ends[:, None, 1] - starts[None, :, 1])
    gap_r = np.hypot(ends[:, None, 2] - starts[None, :, 2], ends[:, None, 3] - starts[None, :, 3])
    for a, b in zip(*np.nonzero((gap_l <= JOIN_M) & (gap_r <= JOIN_M))):  # rule 5
        if a != b:
            lanelets[ids[a]]["succ"].append(ids[b])
            lanelets[ids[b]]["pred"].append(ids[a])
    return lanelets


def lanelet2_map(path) -> LaneMap:
    """The LaneMap of a Lanelet2 map file (LaneMap.paths / paths_many: each vehicle's lanes ahead)."""
    return LaneMap(read_lanelet2(path))
