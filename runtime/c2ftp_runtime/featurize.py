"""Scene featurization: tracks on a 5 Hz grid -> hist / nbrs / nbrs_mask (CS-LSTM rules).

This is the single implementation of the featurizer rules. The training-side data
pipeline (``c2ftp.data``) and the runtime's ``Predictor.predict_tracks`` both call it.

Frames (frames.py, docs/FRAMES.md): tracks come in any planar frame (metres). Each target
gets its own frame at the prediction time t: origin at its position, y along its direction
of travel (the row's heading when given, else its own motion), x to the right of travel.
Every position of its sample (history, neighbours, future) is expressed in that frame.

Lane columns: when the target's and the neighbour's rows both carry a lane id (>= 0, lanes
ascending to the right), the column is the lane difference; otherwise it is the lateral
offset in the target's frame in lane widths, rounded half up; by lane ids, a neighbour
whose lateral offset is more than ``lane_mismatch_m`` from its column's (lane difference x
``lane_width_m``) is on another road and left out. A neighbour whose direction of travel is
known and differs from the target's by more than ``max_heading_diff_deg`` is oncoming or
crossing traffic and never enters the grid.

Grid: 13 longitudinal cells of ``cell_m`` by 3 lane columns (left, own, right); cell
``col * grid_rows + row`` with ``row = floor((dy + half_range_m) / cell_m + 0.5)``
(round half up). The target occupies row 6 of column 1 (cell 19), which stays empty.
"""
from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from .errors import InputError
from .frames import forward_from_heading, motion_forward, to_frame


@dataclass(frozen=True)
class FeatureSpec:
    """Sampling and grid geometry shared by the data pipeline, the model and the bundle."""

    dt_s: float = 0.2
    num_hist_steps: int = 16
    num_fut_steps: int = 25
    grid_rows: int = 13
    grid_cols: int = 3
    cell_m: float = 4.572  # 15 ft
    lane_width_m: float = 3.7  # lateral columns when a row has no lane id
    heading_window_s: float = 1.0  # motion heading over the last second ...
    min_motion_m: float = 1.0  # ... when the target moved at least this far
    max_heading_diff_deg: float = 60.0  # neighbours driving more than this apart are left out
    # a neighbour placed by lane ids whose lateral offset is this far from its column's
    # (lane difference x lane_width_m) is on another road whose lane ids happen to match
    lane_mismatch_m: float = 5.5

    @property
    def half_range_m(self) -> float:
        return self.cell_m * (self.grid_rows - 1) / 2.0

    @property
    def heading_window_steps(self) -> int:
        return max(1, int(round(self.heading_window_s / self.dt_s)))

    @property
    def min_heading_cos(self) -> float:
        """cos(max_heading_diff_deg): the least dot product of two same-way directions."""
        return float(np.cos(np.deg2rad(self.max_heading_diff_deg)))

    @property
    def num_cells(self) -> int:
        return self.grid_rows * self.grid_cols

    @property
    def target_cell(self) -> int:
        return (self.grid_cols // 2) * self.grid_rows + self.grid_rows // 2

    def to_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict) -> "FeatureSpec":
        allowed = set(cls.__dataclass_fields__)
        unknown = set(d) - allowed
        if unknown:
            raise InputError(f"unknown feature-spec keys {sorted(unknown)}; allowed: {sorted(allowed)}")
        return cls(**d)


DEFAULT_SPEC = FeatureSpec()


@dataclass
class GridTracks:
    """One recording's tracks resampled on the dt grid, as a dense [V, S] table.

    ``row[v, s]`` is the index into the flat arrays of vehicle v at step s (-1: absent).
    ``fwd_x, fwd_y`` are the rows' directions of travel from a given heading (NaN: none);
    ``lane`` < 0 means no lane id.
    """

    vehicle_ids: np.ndarray  # [V] int64
    step0: int  # absolute step of column 0
    row: np.ndarray  # [V, S] int64
    x: np.ndarray  # [N] float64
    y: np.ndarray  # [N] float64
    lane: np.ndarray  # [N] int64
    fwd_x: np.ndarray  # [N] float64
    fwd_y: np.ndarray  # [N] float64

    @property
    def present(self) -> np.ndarray:
        return self.row >= 0


def on_grid(t_s: np.ndarray, dt_s: float, tol_s: float = 1e-3) -> tuple[np.ndarray, np.ndarray]:
    """Absolute step index of each time and whether it lies on the dt grid."""
    steps = np.floor(t_s / dt_s + 0.5).astype(np.int64)
    keep = np.abs(t_s - steps * dt_s) < tol_s
    return steps, keep


def grid_tracks(vehicle_id: np.ndarray, step: np.ndarray, x: np.ndarray, y: np.ndarray,
                lane: np.ndarray | None = None, heading_rad: np.ndarray | None = None) -> GridTracks:
    """Dense [V, S] index of one recording's rows (already on the grid, any order).

    ``lane`` None: no lane ids; ``heading_rad`` None (or NaN rows): directions from motion.
    Raises InputError when a vehicle has two rows at one step or a value is not finite.
    """
    vehicle_id = np.asarray(vehicle_id, dtype=np.int64)
    step = np.asarray(step, dtype=np.int64)
    x = np.asarray(x, dtype=np.float64)
    y = np.asarray(y, dtype=np.float64)
    n = vehicle_id.shape[0]
    lane = np.full(n, -1, np.int64) if lane is None else np.asarray(lane, dtype=np.int64)
    heading = np.full(n, np.nan) if heading_rad is None else np.asarray(heading_rad, dtype=np.float64)
    for name, arr in (("step", step), ("x", x), ("y", y), ("lane", lane), ("heading_rad", heading)):
        if arr.shape != (n,):
            raise InputError(f"{name} has shape {arr.shape}, expected ({n},) like vehicle_id")
    for name, arr in (("x", x), ("y", y)):
        if not np.all(np.isfinite(arr)):
            bad = int(np.flatnonzero(~np.isfinite(arr))[0])
            raise InputError(f"{name}[{bad}] = {arr[bad]} is not finite")
    if n == 0:
        raise InputError("no track rows on the time grid: expected at least one")
    vids, vidx = np.unique(vehicle_id, return_inverse=True)
    step0 = int(step.min())
    num_steps = int(step.max()) - step0 + 1
    row = np.full((vids.shape[0], num_steps), -1, dtype=np.int64)
    flat = vidx * num_steps + (step - step0)
    if np.unique(flat).shape[0] != n:
        dup = np.flatnonzero(np.bincount(flat) > 1)[0]
        raise InputError(f"vehicle {vids[dup // num_steps]} has two rows at step "
                         f"{dup % num_steps + step0}: expected one row per vehicle and time")
    check_headings(heading)
    row.reshape(-1)[flat] = np.arange(n)
    fx, fy = forward_from_heading(heading)
    return GridTracks(vehicle_ids=vids, step0=step0, row=row, x=x, y=y, lane=lane, fwd_x=fx, fwd_y=fy)


def window_complete(present: np.ndarray, before: int, after: int) -> np.ndarray:
    """[V, S] bool: present at every step s-before .. s+after (within the table)."""
    v, s = present.shape
    c = np.zeros((v, s + 1), dtype=np.int64)
    np.cumsum(present, axis=1, out=c[:, 1:])
    out = np.zeros((v, s), dtype=bool)
    lo = np.arange(s) - before
    hi = np.arange(s) + after + 1
    ok = (lo >= 0) & (hi <= s)
    cols = np.flatnonzero(ok)
    out[:, cols] = (c[:, hi[cols]] - c[:, lo[cols]]) == (before + after + 1)
    return out


@dataclass
class SceneFeatures:
    """Model inputs for a set of anchors (target vehicle, step) of one recording."""

    hist: np.ndarray  # [A, num_hist_steps, 2] float32, m, target frame
    nbrs: np.ndarray  # [A, num_cells, num_hist_steps, 2] float32, zero where absent
    nbrs_mask: np.ndarray  # [A, num_cells] bool
    origin_xy: np.ndarray  # [A, 2] float64, m: each target's position now, caller's frame
    forward_xy: np.ndarray  # [A, 2] float64: its unit direction of travel, caller's frame


def forward_of(g: GridTracks, v: np.ndarray, s: np.ndarray, spec: FeatureSpec):
    """Direction of travel of (vehicle, column) pairs (frames.py rule 2): the row's heading
    when given, else its motion. Returns (f_x, f_y, known) [P]."""
    r = g.row[v, s]
    fx, fy, known = motion_forward(g.x, g.y, g.row, v, s, spec.heading_window_steps,
                                   spec.num_hist_steps - 1, spec.min_motion_m)
    given = np.isfinite(g.fwd_x[r])
    fx[given], fy[given] = g.fwd_x[r][given], g.fwd_y[r][given]
    return fx, fy, known | given


def featurize(g: GridTracks, anchor_v: np.ndarray, anchor_s: np.ndarray,
              spec: FeatureSpec = DEFAULT_SPEC, chunk: int = 200_000) -> SceneFeatures:
    """hist / nbrs / nbrs_mask for anchors (vehicle index into g, column index into g.row).

    Every anchor must have the full history (checked). A neighbour occupies a cell only if
    it has the full history too; when two vehicles fall in one cell the one closest to the
    cell centre is kept, ties by the lower vehicle id.
    """
    anchor_v = np.asarray(anchor_v, dtype=np.int64)
    anchor_s = np.asarray(anchor_s, dtype=np.int64)
    th = spec.num_hist_steps
    has_hist = window_complete(g.present, th - 1, 0)
    if anchor_v.size and not np.all(has_hist[anchor_v, anchor_s]):
        raise InputError("an anchor lacks the full history of "
                         f"{th} steps at dt {spec.dt_s} s: expected complete histories")
    a = anchor_v.shape[0]
    offs = np.arange(-(th - 1), 1)
    ref_row = g.row[anchor_v, anchor_s]
    ox, oy = g.x[ref_row], g.y[ref_row]
    fx, fy, _ = forward_of(g, anchor_v, anchor_s, spec)
    hrows = g.row[anchor_v[:, None], anchor_s[:, None] + offs[None, :]]  # [A, th]
    hx, hy = to_frame(ox[:, None], oy[:, None], fx[:, None], fy[:, None], g.x[hrows], g.y[hrows])
    hist = np.stack([hx, hy], axis=-1)

    nbrs = np.zeros((a, spec.num_cells, th, 2), dtype=np.float32)
    mask = np.zeros((a, spec.num_cells), dtype=bool)

    # Candidate neighbours: every (vehicle, step) with a full history, grouped by step.
    cand_v, cand_s = np.nonzero(has_hist)
    order = np.argsort(cand_s, kind="stable")
    cand_v, cand_s = cand_v[order], cand_s[order]
    cfx, cfy, cknown = forward_of(g, cand_v, cand_s, spec)
    start = np.searchsorted(cand_s, anchor_s, side="left")
    stop = np.searchsorted(cand_s, anchor_s, side="right")
    counts = stop - start
    ref_lane = g.lane[ref_row]
    side = spec.grid_cols // 2
    for c0 in range(0, a, chunk):
        c1 = min(a, c0 + chunk)
        cnt = counts[c0:c1]
        pa = np.repeat(np.arange(c0, c1), cnt)  # anchor of each pair
        first = np.repeat(start[c0:c1] - np.concatenate([[0], np.cumsum(cnt)[:-1]]), cnt)
        pc = first + np.arange(pa.shape[0])  # candidate index of each pair
        pv = cand_v[pc]
        prow = g.row[pv, anchor_s[pa]]
        lx, ly = to_frame(ox[pa], oy[pa], fx[pa], fy[pa], g.x[prow], g.y[prow])
        lanes = (g.lane[prow] >= 0) & (ref_lane[pa] >= 0)
        dcol = np.where(lanes, g.lane[prow] - ref_lane[pa],
                        np.floor(lx / spec.lane_width_m + 0.5).astype(np.int64))
        same_way = ~cknown[pc] | (fx[pa] * cfx[pc] + fy[pa] * cfy[pc] >= spec.min_heading_cos)
        same_road = ~lanes | (np.abs(lx - dcol * spec.lane_width_m) <= spec.lane_mismatch_m)
        keep = ((pv != anchor_v[pa]) & (np.abs(dcol) <= side) & (np.abs(ly) < spec.half_range_m) & same_way
                & same_road)
        pa, pv, dcol, ly = pa[keep], pv[keep], dcol[keep], ly[keep]
        rowpos = (ly + spec.half_range_m) / spec.cell_m
        grow = np.floor(rowpos + 0.5).astype(np.int64)
        cell = (dcol + side) * spec.grid_rows + grow
        keep = cell != spec.target_cell
        pa, pv, cell, dist = pa[keep], pv[keep], cell[keep], np.abs(rowpos - grow)[keep]
        # one vehicle per (anchor, cell): the closest to the cell centre, ties by id
        order = np.lexsort((g.vehicle_ids[pv], dist, cell, pa))
        pa, pv, cell = pa[order], pv[order], cell[order]
        firsts = np.ones(pa.shape[0], dtype=bool)
        firsts[1:] = (pa[1:] != pa[:-1]) | (cell[1:] != cell[:-1])
        pa, pv, cell = pa[firsts], pv[firsts], cell[firsts]
        nrows = g.row[pv[:, None], anchor_s[pa][:, None] + offs[None, :]]
        nx, ny = to_frame(ox[pa][:, None], oy[pa][:, None], fx[pa][:, None], fy[pa][:, None],
                          g.x[nrows], g.y[nrows])
        nbrs[pa, cell, :, 0] = nx
        nbrs[pa, cell, :, 1] = ny
        mask[pa, cell] = True
    return SceneFeatures(hist=hist.astype(np.float32), nbrs=nbrs, nbrs_mask=mask,
                         origin_xy=np.stack([ox, oy], axis=-1), forward_xy=np.stack([fx, fy], axis=-1))


def check_headings(heading_rad) -> None:
    """Headings per row: finite radians or NaN (none); InputError naming the first infinite one."""
    h = np.asarray(heading_rad, dtype=np.float64)
    if np.any(np.isinf(h)):
        bad = int(np.flatnonzero(np.isinf(h).reshape(-1))[0])
        raise InputError(f"heading_rad[{bad}] = {h.reshape(-1)[bad]} is not finite (NaN means: no heading)")


def check_track_arrays(vehicle_id, t_s, x_m, y_m, lane=None, heading_rad=None) -> dict:
    """Raw track rows: 1-D arrays of equal length, finite times and positions, headings finite
    or NaN (none), strictly increasing times within each vehicle (in input order) -> the
    arrays by name (lane and heading_rad only when given). InputError naming the first bad
    row (its index in the input)."""
    arrays = {"vehicle_id": vehicle_id, "t_s": t_s, "x_m": x_m, "y_m": y_m}
    if lane is not None:
        arrays["lane"] = lane
    if heading_rad is not None:
        arrays["heading_rad"] = heading_rad
    arrays = {k: np.asarray(v) for k, v in arrays.items()}
    n = arrays["vehicle_id"].shape
    for k, v in arrays.items():
        if v.ndim != 1 or v.shape != n:
            raise InputError(f"{k} has shape {v.shape}; expected a 1-D array of shape {n} like vehicle_id")
    if n[0] == 0:
        raise InputError("empty scene: expected at least one track row")
    t = arrays["t_s"].astype(np.float64)
    for k in ("t_s", "x_m", "y_m"):
        v = arrays[k].astype(np.float64)
        if not np.all(np.isfinite(v)):
            bad = int(np.flatnonzero(~np.isfinite(v))[0])
            raise InputError(f"{k}[{bad}] = {v[bad]} is not finite")
    if "heading_rad" in arrays:
        check_headings(arrays["heading_rad"])
    vid = arrays["vehicle_id"].astype(np.int64)
    order = np.argsort(vid, kind="stable")  # input order within each vehicle
    same = vid[order][1:] == vid[order][:-1]
    bad = np.flatnonzero(same & (t[order][1:] <= t[order][:-1]))
    if bad.size:
        i = int(order[bad[0] + 1])
        raise InputError(f"vehicle {vid[i]}: t_s[{i}] = {t[i]} does not increase after "
                         f"{t[order][bad[0]]}: expected strictly increasing times within a vehicle")
    return arrays


def featurize_scene(vehicle_id, t_s, x_m, y_m, lane=None, spec: FeatureSpec = DEFAULT_SPEC,
                    tol_s: float = 1e-3, heading_rad=None):
    """Raw tracks of one scene -> features of every vehicle with a full history at the
    latest time.

    Inputs are 1-D arrays of equal length (any order, any rate whose samples fall on the
    dt grid counted back from the latest time), x/y in any planar frame (metres). ``lane``
    (ids ascending to the right, < 0: none) and ``heading_rad`` (radians from +x, NaN: none)
    are optional. Returns ``(vehicle_ids [A], SceneFeatures)``.
    """
    arrays = check_track_arrays(vehicle_id, t_s, x_m, y_m, lane, heading_rad)
    t = arrays["t_s"].astype(np.float64)
    t_now = float(t.max())
    steps, keep = on_grid(t - t_now, spec.dt_s, tol_s)
    keep &= steps > -spec.num_hist_steps
    opt = {k: (arrays[k][keep] if k in arrays else None) for k in ("lane", "heading_rad")}
    g = grid_tracks(arrays["vehicle_id"][keep], steps[keep], arrays["x_m"][keep],
                    arrays["y_m"][keep], opt["lane"], opt["heading_rad"])
    has_hist = window_complete(g.present, spec.num_hist_steps - 1, 0)
    last = g.row.shape[1] - 1
    anchor_v = np.flatnonzero(has_hist[:, last])
    feats = featurize(g, anchor_v, np.full(anchor_v.shape, last), spec)
    return g.vehicle_ids[anchor_v], feats
