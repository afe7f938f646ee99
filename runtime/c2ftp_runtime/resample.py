"""Tracks at any rate and jitter -> rows on the model's grid, anchored at the query time.

The rule (one place; ``Predictor.predict_tracks``, ``ScenePredictor`` and the CLI use it):

(1) the grid: t_now - k dt_s, k = num_steps-1 .. 0 (3 s at 0.2 s for the shipped bundles),
    t_now = the query time (default: the latest row);
(2) a vehicle's track is its rows up to t_now; a gap between consecutive rows longer than
    ``max_gap_s`` splits it, and only the part after the last such gap counts;
(3) a vehicle is *present* when its last row is at most ``max_gap_s`` before t_now; others
    are left out (neither targets nor neighbours);
(4) positions at grid times inside the track: linear interpolation between the two rows
    around it (a row within 1 us of a grid time is taken as it is, so on-grid input passes
    unchanged); after the last row (a dropout of at most ``max_gap_s``): the last row's
    position moved on at the velocity of the last two rows;
    headings: the interpolated unit vectors' direction (on the circle; NaN when either row
    has none); lanes: the nearer row's;
(5) status by the history covered: "full" (every grid step), "short" (at least
    ``min_history_s`` but not all: the missing earlier steps are filled by moving the first
    covered position back at the velocity over the first covered second, so the vehicle is
    predicted and counts as a neighbour), "too_short" (less: not predicted, not a
    neighbour).

The shipped bundles were trained on full 3 s histories only: a "short" target's prediction
rests on that constant-velocity fill (docs/RESULTS.md reports its accuracy by history length).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .errors import InputError

FULL, SHORT, TOO_SHORT = "full", "short", "too_short"
EXACT_S = 1e-6  # a row this close to a grid time is the grid sample itself


@dataclass(frozen=True)
class ResampleRule:
    """How tracks become grid rows (see the module docstring); seconds."""
    dt_s: float = 0.2
    num_steps: int = 16
    max_gap_s: float = 0.5
    min_history_s: float = 0.4

    def __post_init__(self):
        if not (self.dt_s > 0 and np.isfinite(self.dt_s)):
            raise InputError(f"dt_s={self.dt_s!r}; expected a positive number of seconds")
        if not (isinstance(self.num_steps, (int, np.integer)) and self.num_steps >= 2):
            raise InputError(f"num_steps={self.num_steps!r}; expected an integer >= 2")
        if not (self.max_gap_s >= self.dt_s):
            raise InputError(f"max_gap_s={self.max_gap_s!r}; expected at least dt_s = {self.dt_s} s")
        span = (self.num_steps - 1) * self.dt_s
        if not (0 <= self.min_history_s <= span):
            raise InputError(f"min_history_s={self.min_history_s!r}; expected 0 .. {span:g} s (the full history)")


@dataclass
class Resampled:
    """Grid rows of the present vehicles with enough history, and every present vehicle's status."""
    vehicle_id: np.ndarray  # [R] rows on the grid (vehicles "full" or "short")
    t_s: np.ndarray
    x_m: np.ndarray
    y_m: np.ndarray
    lane: np.ndarray  # [R] int64, -1: none
    heading_rad: np.ndarray | None  # [R] or None when the input had none
    present_ids: np.ndarray  # [P] every present vehicle
    status: np.ndarray  # [P] FULL / SHORT / TOO_SHORT
    history_s: np.ndarray  # [P] seconds of history covered by its track (at most the full span)
    t_now: float


def _heading_at(th, hd, g):
    """Headings at times g inside rows (th [>= 2], hd): the direction of the linearly
    interpolated unit vectors; NaN where either row around g has none."""
    out = np.arctan2(np.interp(g, th, np.sin(hd)), np.interp(g, th, np.cos(hd)))
    j = np.clip(np.searchsorted(th, g), 1, th.size - 1)
    return np.where(np.isnan(hd[j]) | np.isnan(hd[j - 1]), np.nan, out)


def fill_history(xy: np.ndarray, n: int, dt_s: float) -> np.ndarray:
    """Short histories [B, m, 2] (the last m grid steps, m >= 1) -> [B, n, 2]: the n - m
    missing earlier steps continue the first covered position back at the velocity over the
    first covered second (or what there is of it; standing when m = 1) -- rule (5)."""
    xy = np.asarray(xy, dtype=np.float64)
    b, m, _ = xy.shape
    if not 1 <= m <= n:
        raise InputError(f"history of {m} steps; expected 1 .. {n}")
    k = min(m - 1, max(1, int(round(1.0 / dt_s))))
    v = (xy[:, k] - xy[:, 0]) / (k * dt_s) if k else np.zeros((b, 2))
    back = -dt_s * np.arange(n - m, 0, -1, dtype=np.float64)  # the missing steps' times before the first
    return np.concatenate([xy[:, :1] + v[:, None, :] * back[None, :, None], xy], axis=1)


def resample_tracks(vehicle_id, t_s, x_m, y_m, lane=None, heading_rad=None, t_now: float | None = None,
                    rule: ResampleRule = ResampleRule()) -> Resampled:
    """1-D arrays of equal length (validated by the caller: finite, per vehicle strictly
    increasing times) -> Resampled by the module's rule."""
    vid = np.asarray(vehicle_id, dtype=np.int64)
    t = np.asarray(t_s, dtype=np.float64)
    x = np.asarray(x_m, dtype=np.float64)
    y = np.asarray(y_m, dtype=np.float64)
    ln = np.full(vid.shape, -1, np.int64) if lane is None else np.asarray(lane, dtype=np.int64)
    hd = None if heading_rad is None else np.asarray(heading_rad, dtype=np.float64)
    now = float(t.max()) if t_now is None else float(t_now)
    n = rule.num_steps
    grid = now - rule.dt_s * np.arange(n - 1, -1, -1, dtype=np.float64)  # [n], ascending, ends at now
    order = np.lexsort((t, vid))
    vid, t, x, y, ln = vid[order], t[order], x[order], y[order], ln[order]
    hd = None if hd is None else hd[order]
    starts = np.flatnonzero(np.r_[True, vid[1:] != vid[:-1]])
    ends = np.r_[starts[1:], vid.size]
    rows = {k: [] for k in ("vehicle_id", "t_s", "x_m", "y_m", "lane", "heading_rad")}
    present, status, covered = [], [], []
    for a, b in zip(starts, ends):
        sl = slice(a, a + int(np.searchsorted(t[a:b], now + EXACT_S, side="right")))
        tv, xv, yv, lv = t[sl], x[sl], y[sl], ln[sl]
        if tv.size == 0 or now - tv[-1] > rule.max_gap_s + EXACT_S:
            continue  # (3) not present
        gaps = np.flatnonzero(np.diff(tv) > rule.max_gap_s + EXACT_S)
        first = int(gaps[-1]) + 1 if gaps.size else 0  # (2) the part after the last long gap
        tv, xv, yv, lv = tv[first:], xv[first:], yv[first:], lv[first:]
        hv = None if hd is None else hd[sl][first:]
        present.append(int(vid[a]))
        have = grid >= tv[0] - EXACT_S
        m = int(have.sum())
        hist_s = min((m - 1) * rule.dt_s, now - tv[0]) if m else 0.0
        covered.append(max(hist_s, 0.0))
        if m == n:
            status.append(FULL)
        elif m >= 1 and (m - 1) * rule.dt_s >= rule.min_history_s - EXACT_S:
            status.append(SHORT)
        else:
            status.append(TOO_SHORT)
            continue
        g = grid[have]
        gx, gy = np.interp(g, tv, xv), np.interp(g, tv, yv)  # (4) inside the track
        after = g > tv[-1] + EXACT_S
        if after.any():
            v = ((xv[-1] - xv[-2]) / (tv[-1] - tv[-2]), (yv[-1] - yv[-2]) / (tv[-1] - tv[-2])) if tv.size > 1 else (0.0, 0.0)
            gx[after] = xv[-1] + v[0] * (g[after] - tv[-1])
            gy[after] = yv[-1] + v[1] * (g[after] - tv[-1])
        j = np.searchsorted(tv, g)  # exact rows as they are; lanes from the nearer row
        jl, jr = np.clip(j - 1, 0, tv.size - 1), np.clip(j, 0, tv.size - 1)
        near = np.where(np.abs(tv[jr] - g) <= np.abs(g - tv[jl]), jr, jl)
        exact = np.abs(tv[near] - g) <= EXACT_S
        gx[exact], gy[exact] = xv[near[exact]], yv[near[exact]]
        gl = lv[near]
        gh = None
        if hv is not None:
            gh = _heading_at(tv, hv, g) if tv.size > 1 else np.full(g.shape, hv[0])
            gh[exact] = hv[near[exact]]
        if m < n:  # (5) fill the earlier steps at the velocity over the first covered second
            filled = fill_history(np.stack([gx, gy], axis=-1)[None], n, rule.dt_s)[0]
            gx, gy = filled[:, 0], filled[:, 1]
            gl = np.r_[np.full(n - m, gl[0]), gl]
            if gh is not None:
                gh = np.r_[np.full(n - m, gh[0]), gh]
        rows["vehicle_id"].append(np.full(n, vid[a], np.int64))
        rows["t_s"].append(grid.copy())
        rows["x_m"].append(gx)
        rows["y_m"].append(gy)
        rows["lane"].append(gl.astype(np.int64))
        if gh is not None:
            rows["heading_rad"].append(gh)
    cat = {k: (np.concatenate(v) if v else np.zeros(0)) for k, v in rows.items()}
    return Resampled(vehicle_id=cat["vehicle_id"].astype(np.int64), t_s=cat["t_s"], x_m=cat["x_m"], y_m=cat["y_m"],
                     lane=cat["lane"].astype(np.int64), heading_rad=None if hd is None else cat["heading_rad"],
                     present_ids=np.asarray(present, np.int64), status=np.asarray(status, dtype=object),
                     history_s=np.asarray(covered, np.float64), t_now=now)
