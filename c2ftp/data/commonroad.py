"""CommonRoad XML scenes (2020a) -> track table in the along-road frame.

A small ElementTree reader (no commonroad-io needed). The road direction is the
length-weighted mean direction of the lanelet centre lines (from first to last point,
which is the driving direction); positions are rotated so that y grows along it and x to
its right. A lanelet's lane number is 1 + the number of ``adjacentLeft`` (same direction)
hops to the leftmost lanelet; a vehicle's lane is that of the lanelet containing it (the
nearest centre line when it is in none). Each scene is its own recording.
"""
from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

from .tracks import DataFormatError, TrackTable


def _points(elem, path) -> np.ndarray:
    pts = [(float(p.findtext("x")), float(p.findtext("y"))) for p in elem.findall("point")]
    if len(pts) < 2:
        raise DataFormatError(f"{path}: a lanelet bound has {len(pts)} points; expected >= 2")
    return np.array(pts)


def _lanelets(root, path):
    lanelets = {}
    for ll in root.findall("lanelet"):
        lid = int(ll.get("id"))
        left = _points(ll.find("leftBound"), path)
        right = _points(ll.find("rightBound"), path)
        adj_l = ll.find("adjacentLeft")
        same_l = adj_l is not None and adj_l.get("drivingDir") == "same"
        lanelets[lid] = {"left": left, "right": right,
                         "adj_left": int(adj_l.get("ref")) if same_l else None}
    if not lanelets:
        raise DataFormatError(f"{path}: no <lanelet> elements: expected a CommonRoad scene")
    return lanelets


def _lane_numbers(lanelets) -> dict[int, int]:
    out = {}
    for lid in lanelets:
        hops, cur, seen = 0, lid, {lid}
        while lanelets[cur]["adj_left"] is not None and lanelets[cur]["adj_left"] in lanelets:
            cur = lanelets[cur]["adj_left"]
            if cur in seen:
                break
            seen.add(cur)
            hops += 1
        out[lid] = hops + 1
    return out


def _inside(px, py, poly) -> np.ndarray:
    """Even-odd rule point-in-polygon, vectorised over points."""
    x0, y0 = poly[:, 0], poly[:, 1]
    x1, y1 = np.roll(x0, -1), np.roll(y0, -1)
    px, py = px[:, None], py[:, None]
    crosses = ((y0 > py) != (y1 > py))
    with np.errstate(divide="ignore", invalid="ignore"):
        xint = x0 + (py - y0) * (x1 - x0) / (y1 - y0)
    return np.count_nonzero(crosses & (px < xint), axis=1) % 2 == 1


def road_direction(lanelets) -> np.ndarray:
    d = np.zeros(2)
    for ll in lanelets.values():
        c = (ll["left"] + ll["right"]) / 2.0
        d += c[-1] - c[0]
    n = np.linalg.norm(d)
    if n == 0:
        raise DataFormatError("lanelet centre lines have no net direction")
    return d / n


def read_commonroad(path: Path) -> TrackTable:
    path = Path(path)
    try:
        root = ET.parse(path).getroot()
    except ET.ParseError as e:
        raise DataFormatError(f"{path}: line {e.position[0]}: not valid XML: {e}") from e
    except OSError as e:
        raise DataFormatError(f"{path}: cannot read: {e}") from e
    if root.tag != "commonRoad":
        raise DataFormatError(f"{path}: root element <{root.tag}>; expected <commonRoad>")
    dt = float(root.get("timeStepSize", "0.1"))
    scene = root.get("benchmarkID") or path.stem
    lanelets = _lanelets(root, path)
    lane_no = _lane_numbers(lanelets)
    d = road_direction(lanelets)
    right = np.array([d[1], -d[0]])

    vids, steps, xs, ys, lens, wids = [], [], [], [], [], []
    for ob in root.findall("dynamicObstacle"):
        vid = int(ob.get("id"))
        rect = ob.find("shape/rectangle")
        length = float(rect.findtext("length")) if rect is not None else np.nan
        width = float(rect.findtext("width")) if rect is not None else np.nan
        states = [ob.find("initialState")] + ob.findall("trajectory/state")
        for st in states:
            if st is None:
                continue
            p = st.find("position/point")
            tstep = st.findtext("time/exact")
            if p is None or tstep is None:
                raise DataFormatError(f"{path}: obstacle {vid}: a state without an exact "
                                      "position point and time step")
            vids.append(vid); steps.append(int(tstep))
            xs.append(float(p.findtext("x"))); ys.append(float(p.findtext("y")))
            lens.append(length); wids.append(width)
    if not vids:
        raise DataFormatError(f"{path}: no dynamic obstacles with states")
    vid = np.array(vids, dtype=np.int64)
    step = np.array(steps, dtype=np.int64)
    mx, my = np.array(xs), np.array(ys)

    lane = np.zeros(vid.shape[0], dtype=np.int64)
    best = np.full(vid.shape[0], np.inf)
    for lid, ll in lanelets.items():
        poly = np.vstack([ll["left"], ll["right"][::-1]])
        ins = _inside(mx, my, poly) & (lane == 0)
        lane[ins] = lane_no[lid]
    missing = lane == 0
    if missing.any():
        for lid, ll in lanelets.items():
            c = (ll["left"] + ll["right"]) / 2.0
            dist = np.min(np.hypot(mx[missing, None] - c[None, :, 0],
                                   my[missing, None] - c[None, :, 1]), axis=1)
            sub = np.flatnonzero(missing)
            better = dist < best[sub]
            best[sub[better]] = dist[better]
            lane[sub[better]] = lane_no[lid]
    order = np.lexsort((step, vid))
    t = step * dt
    return TrackTable(recording=np.full(vid.shape[0], scene), vehicle_id=vid[order],
                      t_s=t[order], x_m=(mx * right[0] + my * right[1])[order],
                      y_m=(mx * d[0] + my * d[1])[order], lane=lane[order],
                      length_m=np.array(lens)[order], width_m=np.array(wids)[order])
