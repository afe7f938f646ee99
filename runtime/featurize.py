"""Scene featurization: tracks on a 5 Hz grid -> hist / nbrs / nbrs_mask (CS-LSTM rules).

This is the single implementation of the featurizer rules. The training-side data
pipeline (``c2ftp.data``) and the runtime's ``Predictor.predict_tracks`` both call it.

Frame conventions (DESIGN.md §1): x is lateral (m, growing to the right of travel), y is
longitudinal (m, growing along travel), lanes ascend to the right. Every position is
expressed relative to the target's position at the prediction time t.

Grid: 13 longitudinal cells of ``cell_m`` by 3 lane columns (left, own, right); cell
``col * grid_rows + row`` with ``row = floor((dy + half_range_m) / cell_m + 0.5)``
(round half up). The target occupies row 6 of column 1 (cell 19), which stays empty.
"""
from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from .errors import InputError


@dataclass(frozen=True)
class FeatureSpec:
    """Sampling and grid geometry shared by the data pipeline, the model and the bundle."""

    dt_s: float = 0.2
    num_hist_steps: int = 16
    num_fut_steps: int = 25
    grid_rows: int = 13
    grid_cols: int = 3
    cell_m: float = 4.572  # 15 ft

    @property
    def half_range_m(self) -> float:
        return self.cell_m * (self.grid_rows - 1) / 2.0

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
    """

    vehicle_ids: np.ndarray  # [V] int64
    step0: int  # absolute step of column 0
    row: np.ndarray  # [V, S] int64
    x: np.ndarray  # [N] float64
    y: np.ndarray  # [N] float64
    lane: np.ndarray  # [N] int64

    @property
    def present(self) -> np.ndarray:
        return self.row >= 0


def on_grid(t_s: np.ndarray, dt_s: float, tol_s: float = 1e-3) -> tuple[np.ndarray, np.ndarray]:
    """Absolute step index of each time and whether it lies on the dt grid."""
    steps = np.floor(t_s / dt_s + 0.5).astype(np.int64)
    keep = np.abs(t_s - steps * dt_s) < tol_s
    return steps, keep


def grid_tracks(vehicle_id: np.ndarray, step: np.ndarray, x: np.ndarray, y: np.ndarray,
                lane: np.ndarray) -> GridTracks:
    """Dense [V, S] index of one recording's rows (already on the grid, any order).

    Raises InputError when a vehicle has two rows at one step or a value is not finite.
    """
    vehicle_id = np.asarray(vehicle_id, dtype=np.int64)
    step = np.asarray(step, dtype=np.int64)
    x = np.asarray(x, dtype=np.float64)
    y = np.asarray(y, dtype=np.float64)
    lane = np.asarray(lane, dtype=np.int64)
    n = vehicle_id.shape[0]
    for name, arr in (("step", step), ("x", x), ("y", y), ("lane", lane)):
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
    row.reshape(-1)[flat] = np.arange(n)
    return GridTracks(vehicle_ids=vids, step0=step0, row=row, x=x, y=y, lane=lane)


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


def featurize(g: GridTracks, anchor_v: np.ndarray, anchor_s: np.ndarray,
              spec: FeatureSpec = DEFAULT_SPEC, chunk: int = 200_000) -> SceneFeatures:
    """hist / nbrs / nbrs_mask for anchors (vehicle index into g, column index into g.row).

    Every anchor must have the full history (checked). A neighbour occupies a cell only if
    it has the full history too; when two vehicles fall in one cell the one closest to the
    cell centre is kept.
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
    ref_x, ref_y = g.x[ref_row], g.y[ref_row]
    hrows = g.row[anchor_v[:, None], anchor_s[:, None] + offs[None, :]]  # [A, th]
    hist = np.stack([g.x[hrows] - ref_x[:, None], g.y[hrows] - ref_y[:, None]], axis=-1)

    nbrs = np.zeros((a, spec.num_cells, th, 2), dtype=np.float32)
    mask = np.zeros((a, spec.num_cells), dtype=bool)

    # Candidate neighbours: every (vehicle, step) with a full history, grouped by step.
    cand_v, cand_s = np.nonzero(has_hist)
    order = np.argsort(cand_s, kind="stable")
    cand_v, cand_s = cand_v[order], cand_s[order]
    start = np.searchsorted(cand_s, anchor_s, side="left")
    stop = np.searchsorted(cand_s, anchor_s, side="right")
    counts = stop - start
    ref_lane = g.lane[ref_row]
    for c0 in range(0, a, chunk):
        c1 = min(a, c0 + chunk)
        cnt = counts[c0:c1]
        pa = np.repeat(np.arange(c0, c1), cnt)  # anchor of each pair
        first = np.repeat(start[c0:c1] - np.concatenate([[0], np.cumsum(cnt)[:-1]]), cnt)
        pc = first + np.arange(pa.shape[0])  # candidate index of each pair
        pv = cand_v[pc]
        prow = g.row[pv, anchor_s[pa]]
        dlane = g.lane[prow] - ref_lane[pa]
        dy = g.y[prow] - ref_y[pa]
        keep = (pv != anchor_v[pa]) & (np.abs(dlane) <= spec.grid_cols // 2) & \
               (np.abs(dy) < spec.half_range_m)
        pa, pv, dlane, dy = pa[keep], pv[keep], dlane[keep], dy[keep]
        rowpos = (dy + spec.half_range_m) / spec.cell_m
        grow = np.floor(rowpos + 0.5).astype(np.int64)
        cell = (dlane + spec.grid_cols // 2) * spec.grid_rows + grow
        keep = cell != spec.target_cell
        pa, pv, cell, dist = pa[keep], pv[keep], cell[keep], np.abs(rowpos - grow)[keep]
        # one vehicle per (anchor, cell): the closest to the cell centre, ties by id
        order = np.lexsort((g.vehicle_ids[pv], dist, cell, pa))
        pa, pv, cell = pa[order], pv[order], cell[order]
        firsts = np.ones(pa.shape[0], dtype=bool)
        firsts[1:] = (pa[1:] != pa[:-1]) | (cell[1:] != cell[:-1])
        pa, pv, cell = pa[firsts], pv[firsts], cell[firsts]
        nrows = g.row[pv[:, None], anchor_s[pa][:, None] + offs[None, :]]
        nbrs[pa, cell, :, 0] = g.x[nrows] - ref_x[pa][:, None]
        nbrs[pa, cell, :, 1] = g.y[nrows] - ref_y[pa][:, None]
        mask[pa, cell] = True
    return SceneFeatures(hist=hist.astype(np.float32), nbrs=nbrs, nbrs_mask=mask)


def featurize_scene(vehicle_id, t_s, x_m, y_m, lane, spec: FeatureSpec = DEFAULT_SPEC,
                    tol_s: float = 1e-3):
    """Raw tracks of one scene -> features of every vehicle with a full history at the
    latest time.

    Inputs are 1-D arrays of equal length (any order, any rate whose samples fall on the
    dt grid counted back from the latest time). Returns ``(vehicle_ids [A], SceneFeatures)``.
    """
    arrays = {"vehicle_id": vehicle_id, "t_s": t_s, "x_m": x_m, "y_m": y_m, "lane": lane}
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
    vid = arrays["vehicle_id"].astype(np.int64)
    order = np.argsort(vid, kind="stable")  # input order within each vehicle
    same = vid[order][1:] == vid[order][:-1]
    bad = np.flatnonzero(same & (t[order][1:] <= t[order][:-1]))
    if bad.size:
        i = int(order[bad[0] + 1])
        raise InputError(f"vehicle {vid[i]}: t_s[{i}] = {t[i]} does not increase after "
                         f"{t[order][bad[0]]}: expected strictly increasing times within a vehicle")
    t_now = float(t.max())
    steps, keep = on_grid(t - t_now, spec.dt_s, tol_s)
    keep &= steps > -spec.num_hist_steps
    g = grid_tracks(arrays["vehicle_id"][keep], steps[keep], arrays["x_m"][keep],
                    arrays["y_m"][keep], arrays["lane"][keep])
    has_hist = window_complete(g.present, spec.num_hist_steps - 1, 0)
    last = g.row.shape[1] - 1
    anchor_v = np.flatnonzero(has_hist[:, last])
    feats = featurize(g, anchor_v, np.full(anchor_v.shape, last), spec)
    return g.vehicle_ids[anchor_v], feats
