"""CommonRoad XML scenes (2020a) -> track table in the scene's own planar frame.

A small ElementTree reader (no commonroad-io needed). Positions stay in the scene's frame
(each target's frame is built later, docs/FRAMES.md). Per row:

- lanelet: the one containing the vehicle whose direction best matches the vehicle's
  orientation (the nearest centre line when it is in none);
- heading: the direction of that lanelet's centre line at the vehicle (first to last point
  is the driving direction): the chord between the centre-line points HEADING_WINDOW_M / 2
  of arc length behind and ahead of the vehicle's projection (cut at the lanelet's ends).
  On an arc the symmetric chord is parallel to the tangent; on a straight road it averages
  out the jitter of single short segments (CommonRoad US-101: median error against the
  vehicles' own 1 s motion 0.55 deg per segment). The lane direction the target frames are
  built from;
- lane: 1 + the number of same-direction ``adjacentLeft`` hops to the leftmost lanelet.
  Lanelets without a same-direction neighbour (maps often leave adjacency out between
  junctions) take the lane of their predecessor, else of their successor, so that a lane
  keeps its number along the road. Oncoming lanes are told apart by direction, not number.

Each scene is its own recording.
"""
from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

from .paths import expand_files
from .tracks import DataFormatError, TrackTable

PATTERNS = ("*.xml",)  # the files of a directory the reader reads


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
        adj = {}
        for side in ("Left", "Right"):
            e = ll.find(f"adjacent{side}")
            same = e is not None and e.get("drivingDir") == "same"
            adj[side] = int(e.get("ref")) if same else None
        lanelets[lid] = {"left": left, "right": right, "adj_left": adj["Left"], "adj_right": adj["Right"],
                         "succ": [int(e.get("ref")) for e in ll.findall("successor")],
                         "pred": [int(e.get("ref")) for e in ll.findall("predecessor")]}
    if not lanelets:
        raise DataFormatError(f"{path}: no <lanelet> elements: expected a CommonRoad scene")
    return lanelets


def _lane_numbers(lanelets) -> dict[int, int]:
    """Lane number of every lanelet (module docstring): adjacency hops, then propagation."""
    def known(lid):
        ll = lanelets[lid]
        return (ll["adj_left"] in lanelets) or (ll["adj_right"] in lanelets)
    out = {}
    for lid in lanelets:
        if not known(lid):
            continue
        hops, cur, seen = 0, lid, {lid}
        while lanelets[cur]["adj_left"] is not None and lanelets[cur]["adj_left"] in lanelets:
            cur = lanelets[cur]["adj_left"]
            if cur in seen:
                break
            seen.add(cur)
            hops += 1
        out[lid] = hops + 1
    for key in ("pred", "succ"):  # predecessors first, then successors, to a fixed point
        changed = True
        while changed:
            changed = False
            for lid in sorted(lanelets):
                if lid in out:
                    continue
                refs = sorted(out[r] for r in lanelets[lid][key] if r in out)
                if refs:
                    out[lid] = refs[0]
                    changed = True
    return {lid: out.get(lid, 1) for lid in lanelets}


HEADING_WINDOW_M = 30.0  # arc length of centre line the heading is the chord of


def _centre_tangents(ll) -> tuple[np.ndarray, np.ndarray]:
    """Centre-line segment starts [M, 2], unit directions [M, 2] and lengths [M] of a lanelet."""
    c = (ll["left"] + ll["right"]) / 2.0
    seg = np.diff(c, axis=0)
    n = np.linalg.norm(seg, axis=1)
    ok = n > 0
    return c[:-1][ok], seg[ok] / n[ok, None], n[ok]


def _point_at(starts, dirs, lengths, s_m):
    """Points [N, 2] at arc lengths s_m [N] (clipped to the polyline) along the segments."""
    cum = np.concatenate([[0.0], np.cumsum(lengths)])
    s_m = np.clip(s_m, 0.0, cum[-1])
    j = np.clip(np.searchsorted(cum, s_m, side="right") - 1, 0, lengths.shape[0] - 1)
    return starts[j] + (s_m - cum[j])[:, None] * dirs[j]


def _nearest_on(px, py, starts, dirs, lengths, window_m: float = HEADING_WINDOW_M):
    """Distance of points to a polyline and its direction there: the unit chord between
    the points window_m / 2 of arc length behind and ahead of the nearest point."""
    rx = px[:, None] - starts[None, :, 0]
    ry = py[:, None] - starts[None, :, 1]
    along = np.clip(rx * dirs[None, :, 0] + ry * dirs[None, :, 1], 0.0, lengths[None, :])
    dist = np.hypot(rx - along * dirs[None, :, 0], ry - along * dirs[None, :, 1])
    rows = np.arange(px.shape[0])
    j = np.argmin(dist, axis=1)
    s_m = np.concatenate([[0.0], np.cumsum(lengths)])[j] + along[rows, j]
    chord = (_point_at(starts, dirs, lengths, s_m + window_m / 2)
             - _point_at(starts, dirs, lengths, s_m - window_m / 2))
    norm = np.linalg.norm(chord, axis=1, keepdims=True)
    d = np.where(norm > 0, chord / np.where(norm > 0, norm, 1.0), dirs[j])
    return dist[rows, j], d


def _inside(px, py, poly) -> np.ndarray:
    """Even-odd rule point-in-polygon, vectorised over points."""
    x0, y0 = poly[:, 0], poly[:, 1]
    x1, y1 = np.roll(x0, -1), np.roll(y0, -1)
    px, py = px[:, None], py[:, None]
    crosses = ((y0 > py) != (y1 > py))
    with np.errstate(divide="ignore", invalid="ignore"):
        xint = x0 + (py - y0) * (x1 - x0) / (y1 - y0)
    return np.count_nonzero(crosses & (px < xint), axis=1) % 2 == 1


def _geometry(lanelets) -> dict:
    """Per lanelet (in the file's order): polygon [P, 2] and centre-line tangents; "boxes":
    every polygon's bounding box [L, 4] (x0, y0, x1, y1) in the same order."""
    out = {lid: (np.vstack([ll["left"], ll["right"][::-1]]), _centre_tangents(ll)) for lid, ll in lanelets.items()}
    return {"lanelets": out, "boxes": np.array([[*p.min(0), *p.max(0)] for p, _ in out.values()]).reshape(-1, 4)}


def _containing(geometry: dict, x: np.ndarray, y: np.ndarray, ori: np.ndarray):
    """Per point: the lanelet containing it whose centre-line direction there (_nearest_on)
    best matches the orientation ``ori`` (the cosine of the angle between them; 0 where ori is
    NaN, so any containing one) -> (lanelet id [N], -1 in none; that cosine [N], -inf in none;
    the direction hx, hy [N], NaN in none). The reader's rule, and LaneMap's."""
    n = x.shape[0]
    score, lid_of = np.full(n, -np.inf), np.full(n, -1, dtype=np.int64)
    hx, hy = np.full(n, np.nan), np.full(n, np.nan)
    b = geometry["boxes"]  # a polygon holds only points of its box: the other lanelets are skipped
    in_box = ((x[:, None] >= b[None, :, 0]) & (x[:, None] <= b[None, :, 2])
              & (y[:, None] >= b[None, :, 1]) & (y[:, None] <= b[None, :, 3]))  # [N, L]
    items = list(geometry["lanelets"].items())
    for i in np.flatnonzero(in_box.any(0)):
        lid, (poly, (starts, dirs, lengths)) = items[i]
        if starts.shape[0] == 0:
            continue
        box = np.flatnonzero(in_box[:, i])
        ins = box[_inside(x[box], y[box], poly)]
        if ins.size:
            _, d = _nearest_on(x[ins], y[ins], starts, dirs, lengths)
            sc = np.where(np.isfinite(ori[ins]), d[:, 0] * np.cos(ori[ins]) + d[:, 1] * np.sin(ori[ins]), 0.0)
            better = sc > score[ins]
            sel = ins[better]
            score[sel], lid_of[sel] = sc[better], lid
            hx[sel], hy[sel] = d[better, 0], d[better, 1]
    return lid_of, score, hx, hy


def _root(path: Path):
    try:
        root = ET.parse(path).getroot()
    except ET.ParseError as e:
        raise DataFormatError(f"{path}: line {e.position[0]}: not valid XML: {e}") from e
    except OSError as e:
        raise DataFormatError(f"{path}: cannot read: {e}") from e
    if root.tag != "commonRoad":
        raise DataFormatError(f"{path}: root element <{root.tag}>; expected <commonRoad>")
    return root


def scene_name(root, path: Path) -> str:
    """The recording name of a scene's rows: its benchmarkID, else the file's stem."""
    return root.get("benchmarkID") or Path(path).stem


def lane_bounds(files, recording: str) -> list[np.ndarray]:
    """The left and right bounds ([P, 2] metres) of every lanelet of the scene named
    ``recording`` among ``files`` (CommonRoad XML; directories expand as the reader's do) ->
    [] if none is, or if the map cannot be read (a map is a picture, never worth a lost run)."""
    try:
        for f in expand_files("commonroad", PATTERNS, files):
            root = _root(f)
            if scene_name(root, f) == recording:
                return [b for ll in _lanelets(root, f).values() for b in (ll["left"], ll["right"])]
    except DataFormatError:
        return []
    return []


def read_commonroad(path: Path) -> TrackTable:
    path = Path(path)
    root = _root(path)
    dt = float(root.get("timeStepSize", "0.1"))
    scene = scene_name(root, path)
    lanelets = _lanelets(root, path)
    lane_no = _lane_numbers(lanelets)

    vids, steps, xs, ys, lens, wids, oris = [], [], [], [], [], [], []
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
            ori = st.findtext("orientation/exact")
            oris.append(float(ori) if ori is not None else np.nan)
    if not vids:
        raise DataFormatError(f"{path}: no dynamic obstacles with states")
    vid = np.array(vids, dtype=np.int64)
    step = np.array(steps, dtype=np.int64)
    mx, my = np.array(xs), np.array(ys)

    ori = np.array(oris)
    n = vid.shape[0]
    # per row: the lanelet containing it whose direction best matches the orientation
    # (any containing one when there is none), else the nearest centre line
    geometry = _geometry(lanelets)
    lid_of, _, hx, hy = _containing(geometry, mx, my, ori)
    lane = np.zeros(n, dtype=np.int64)
    found = np.flatnonzero(lid_of >= 0)
    lane[found] = [lane_no[int(lid)] for lid in lid_of[found]]
    best = np.full(n, np.inf)
    missing = np.flatnonzero(lane == 0)
    if missing.size:
        for lid in lanelets:
            starts, dirs, lengths = geometry["lanelets"][lid][1]
            if starts.shape[0] == 0:
                continue
            dist, d = _nearest_on(mx[missing], my[missing], starts, dirs, lengths)
            better = dist < best[missing]
            sel = missing[better]
            best[sel], lane[sel] = dist[better], lane_no[lid]
            hx[sel], hy[sel] = d[better, 0], d[better, 1]
    heading = np.arctan2(hy, hx)
    order = np.lexsort((step, vid))
    t = step * dt
    return TrackTable(recording=np.full(n, scene), vehicle_id=vid[order], t_s=t[order],
                      x_m=mx[order], y_m=my[order], lane=lane[order],
                      length_m=np.array(lens)[order], width_m=np.array(wids)[order],
                      heading_rad=heading[order])


LANE_PATH_REACH_M = 80.0  # every branch followed this far (5 s at 16 m/s)
MAX_LANE_PATHS = 6


class LaneMap:
    """A scene's lanelets as the runtime's lane paths (c2ftp_runtime/lane_paths.py's input):

    1. A vehicle's lanelet: the reader's (``_containing``: the one containing its position whose
       centre-line direction there best matches its heading), if within 90 degrees of it; none
       (no paths) outside every lanelet or against every direction.
    2. Its paths: that centre line from the vehicle's projection on it, then every successor
       branch (depth first, in the file's order), each cut once it reaches ``reach_m``, at a
       dead end or at a lanelet already on it; at most MAX_LANE_PATHS. Polylines [P, 2], metres,
       the scene's frame.
    """

    def __init__(self, lanelets: dict, reach_m: float = LANE_PATH_REACH_M):
        self.lanelets, self.reach_m = lanelets, float(reach_m)
        self._geometry = _geometry(lanelets)
        self._centres = {lid: (ll["left"] + ll["right"]) / 2.0 for lid, ll in lanelets.items()}

    def lanelets_of(self, x, y, heading_rad) -> np.ndarray:
        """Rule 1 for many vehicles at once (arrays [N]): their lanelet ids [N], -1 for none."""
        x, y, h = (np.atleast_1d(np.asarray(v, dtype=np.float64)) for v in (x, y, heading_rad))
        lid, score, _, _ = _containing(self._geometry, x, y, h)
        return np.where(score > 0, lid, -1)

    def lanelet_of(self, x: float, y: float, heading_rad: float):
        """Rule 1: the lanelet id, or None."""
        lid = int(self.lanelets_of(x, y, heading_rad)[0])
        return lid if lid >= 0 else None

    def paths(self, x: float, y: float, heading_rad: float) -> list[np.ndarray]:
        """Rule 2 for a vehicle at (x, y) heading ``heading_rad`` (radians from +x): [] when it
        is in no lanelet."""
        return self.paths_many([x], [y], [heading_rad])[0]

    def paths_many(self, x, y, heading_rad) -> list[list[np.ndarray]]:
        """``paths`` of many vehicles (arrays [N]), their lanelets found in one pass (rule 1)."""
        lids = self.lanelets_of(x, y, heading_rad)
        return [self._paths_from(int(lid), float(xv), float(yv)) if lid >= 0 else []
                for lid, xv, yv in zip(lids, np.atleast_1d(x), np.atleast_1d(y))]

    def for_targets(self, vehicle_ids, origin_xy, forward_xy) -> dict:
        """{vehicle id: its paths} from each target's position and direction of travel as the
        runtime's featurizer took them (``predict_tracks(..., lane_paths=lanes.for_targets)``: the
        predictor calls it with its targets' frames, so the lanes are looked up where and in the
        direction the prediction is made)."""
        o, f = np.asarray(origin_xy, dtype=np.float64), np.asarray(forward_xy, dtype=np.float64)
        found = self.paths_many(o[:, 0], o[:, 1], np.arctan2(f[:, 1], f[:, 0]))
        return dict(zip(np.asarray(vehicle_ids).tolist(), found))

    def _paths_from(self, lid: int, x: float, y: float) -> list[np.ndarray]:
        """Rule 2 from lanelet ``lid`` for a vehicle at (x, y)."""
        starts, dirs, lengths = self._geometry["lanelets"][lid][1]
        rx, ry = x - starts[:, 0], y - starts[:, 1]
        along = np.clip(rx * dirs[:, 0] + ry * dirs[:, 1], 0, lengths)
        j = int(np.argmin(np.hypot(rx - along * dirs[:, 0], ry - along * dirs[:, 1])))
        cum = np.concatenate([[0.0], np.cumsum(lengths)])
        s0 = float(cum[j] + along[j])
        c = self._centres[lid]
        c_cum = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(c, axis=0).T))])
        head = np.concatenate([_point_at(starts, dirs, lengths, np.array([s0])), c[c_cum > s0]])
        out: list[np.ndarray] = []

        def walk(poly, at, seen):
            length = float(np.sum(np.hypot(*np.diff(poly, axis=0).T)))
            succ = [s for s in self.lanelets[at]["succ"] if s in self.lanelets and s not in seen]
            if length >= self.reach_m or not succ:
                out.append(poly)
                return
            for s in succ:
                if len(out) >= MAX_LANE_PATHS:
                    return
                walk(np.concatenate([poly, self._centres[s][1:]]), s, seen | {s})

        walk(head, lid, {lid})
        return out[:MAX_LANE_PATHS]


def lane_map(files, recording: str) -> LaneMap | None:
    """The LaneMap of the scene named ``recording`` among ``files`` (CommonRoad XML;
    directories expand as the reader's do); None if no file holds it."""
    for f in expand_files("commonroad", PATTERNS, files):
        root = _root(f)
        if scene_name(root, f) == recording:
            return LaneMap(_lanelets(root, f))
    return None
