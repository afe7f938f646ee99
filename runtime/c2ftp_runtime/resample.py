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


def _interp(g, t, f, lo, n_rows, j_le):
    """np.interp(g, t[lo:lo + n_rows], f[lo:lo + n_rows]) for every point at once, bit for bit
    (numpy's own cases): g [P, K] times, lo / n_rows [P, 1] each point's segment, j_le [P, K] how
    many of its rows are at or before g. Before the first row: the first value; at or after the
    last: the last; on a row: that row's value; else slope (f1 - f0) / (t1 - t0) times (g - t0)
    plus f0 between the rows around g."""
    last = lo + n_rows - 1
    j = np.maximum(np.minimum(lo + j_le - 1, last - 1), lo)  # the row at or before g (clipped)
    j1 = np.minimum(j + 1, last)
    dt = t[j1] - t[j]
    between = (f[j1] - f[j]) / np.where(dt > 0, dt, 1.0) * (g - t[j]) + f[j]  # (dt 0: one row, not used)
    out = np.where(t[j] == g, f[j], between)
    out = np.where(j_le == 0, f[lo], out)
    return np.where(j_le >= n_rows, f[last], out)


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
    order = order[t[order] <= now + EXACT_S]  # (2) a vehicle's rows up to t_now
    vid, t, x, y, ln = vid[order], t[order], x[order], y[order], ln[order]
    hd = None if hd is None else hd[order]
    r = vid.size
    first = np.ones(r, bool)
    first[1:] = vid[1:] != vid[:-1]
    starts = np.flatnonzero(first)
    # (2) each vehicle's part after its last long gap: [lo, hi) in the sorted rows
    seg = first.copy()
    seg[1:] |= np.diff(t) > rule.max_gap_s + EXACT_S
    lo = np.maximum.reduceat(np.where(seg, np.arange(r), -1), starts) if r else starts
    hi = np.append(starts[1:], r) if r else starts
    keep = now - t[hi - 1] <= rule.max_gap_s + EXACT_S if r else np.zeros(0, bool)  # (3) present
    ids, lo, hi = vid[starts][keep], lo[keep], hi[keep]
    k0 = np.searchsorted(grid, t[lo] - EXACT_S, side="left")  # the grid steps inside the track: k >= k0
    m = n - k0
    covered = np.maximum(np.where(m > 0, np.minimum((m - 1) * rule.dt_s, now - t[lo]), 0.0), 0.0)
    full = m == n
    short = ~full & (m >= 1) & ((m - 1) * rule.dt_s >= rule.min_history_s - EXACT_S)
    status = np.where(full, FULL, np.where(short, SHORT, TOO_SHORT)).astype(object)
    pick = np.flatnonzero(full | short)
    lo, hi, k0, m = lo[pick, None], hi[pick, None], k0[pick], m[pick]
    p = pick.size
    n_rows = hi - lo  # [P, 1]
    # how many of each vehicle's rows are at or before (j_le) / before (j_lt) each grid time: row i
    # counts from grid step q_i on (q_i = the grid steps < t_i, resp. <= t_i), and q grows along a
    # segment, so the count is a search of (vehicle, step) among the rows' (vehicle, q_i), exact in
    # integers
    seg_len = n_rows[:, 0]
    before = np.cumsum(seg_len) - seg_len  # the picked rows of earlier vehicles
    row = np.repeat(lo[:, 0] - before, seg_len) + np.arange(int(seg_len.sum()))
    base = np.repeat(np.arange(p) * (n + 1), seg_len)
    query = (np.arange(p) * (n + 1))[:, None] + np.arange(n)[None, :]
    before = before[:, None]
    j_le = np.searchsorted(base + np.searchsorted(grid, t[row], side="left"), query, side="right") - before
    j_lt = np.searchsorted(base + np.searchsorted(grid, t[row], side="right"), query, side="right") - before
    g = np.broadcast_to(grid, (p, n))
    gx, gy = _interp(g, t, x, lo, n_rows, j_le), _interp(g, t, y, lo, n_rows, j_le)  # (4) inside the track
    last = hi - 1
    prev = np.maximum(hi - 2, lo)
    two = n_rows > 1
    span = np.where(two, t[last] - t[prev], 1.0)
    vx = np.where(two, (x[last] - x[prev]) / span, 0.0)
    vy = np.where(two, (y[last] - y[prev]) / span, 0.0)
    after = g > t[last] + EXACT_S  # after the last row: moved on at the last two rows' velocity
    gx = np.where(after, x[last] + vx * (g - t[last]), gx)
    gy = np.where(after, y[last] + vy * (g - t[last]), gy)
    jl = lo + np.maximum(j_lt - 1, 0)  # exact rows as they are; lanes from the nearer row (j_lt <= n_rows)
    jr = lo + np.minimum(j_lt, n_rows - 1)
    near = np.where(np.abs(t[jr] - g) <= np.abs(g - t[jl]), jr, jl)
    exact = np.abs(t[near] - g) <= EXACT_S
    gx, gy = np.where(exact, x[near], gx), np.where(exact, y[near], gy)
    gl = ln[near]
    gh = None
    if hd is not None:  # headings: the interpolated unit vectors' direction; NaN where a row around has none
        ang = np.arctan2(_interp(g, t, np.sin(hd), lo, n_rows, j_le), _interp(g, t, np.cos(hd), lo, n_rows, j_le))
        jj = lo + np.maximum(np.minimum(j_lt, n_rows - 1), 1)
        gh = np.where(np.isnan(hd[np.minimum(jj, last)]) | np.isnan(hd[jj - 1]), np.nan, ang)
        gh = np.where(two, gh, hd[lo])
        gh = np.where(exact, hd[near], gh)
    for mm in (np.unique(m[m < n]) if (m < n).any() else ()):  # (5) fill the earlier steps at the velocity over the first covered second
        w = np.flatnonzero(m == mm)
        filled = fill_history(np.stack([gx[w, n - mm:], gy[w, n - mm:]], axis=-1), n, rule.dt_s)
        gx[w], gy[w] = filled[..., 0], filled[..., 1]
        gl[w, :n - mm] = gl[w, n - mm:n - mm + 1]
        if gh is not None:
            gh[w, :n - mm] = gh[w, n - mm:n - mm + 1]
    return Resampled(vehicle_id=np.repeat(ids[pick], n).astype(np.int64), t_s=np.tile(grid, p), x_m=gx.ravel(),
                     y_m=gy.ravel(), lane=gl.ravel().astype(np.int64),
                     heading_rad=None if hd is None else gh.ravel(), present_ids=ids.astype(np.int64),
                     status=status, history_s=covered.astype(np.float64), t_now=now)
