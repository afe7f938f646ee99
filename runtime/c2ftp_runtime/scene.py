"""ScenePredictor: a tracker's object lists in, predictions for every object present out.

    sp = ScenePredictor(bundle_dir)                  # or ScenePredictor(predictor=Predictor(...))
    sp.update(t_s, ids, x_m, y_m)                    # each object list as it comes (any rate, jitter)
    out = sp.predict()                               # every object present at the latest update

Each object keeps a bounded buffer of its recent observations (the history span plus the gap
that may be bridged). ``predict`` resamples them onto the model's grid anchored at the query
time by the rule of resample.py (shared with ``Predictor.predict_tracks``) and reports a
status for every present object: "full" (3 s of history), "short" (``min_history_s`` .. 3 s:
predicted, its missing early history filled at constant velocity) or "too_short" (not
predicted). An object unseen for ``forget_after_s`` is dropped. An id that reappears after a
gap longer than ``max_gap_s``, or jumps faster than ``max_speed_mps`` (a tracker's id switch),
starts a new track of that id (``events``). Refused with InputError, the state untouched:
non-finite values, time going back, duplicate ids in one list, lists whose objects mostly jump
faster than ``max_speed_mps`` (feet or another unit instead of metres).

A per-tick budget (``budget_ms``): objects near the ego position the caller gives, or marked
by it, get the full tau and K; the others fewer reverse steps, down to tau = 0 (their coarse
samples), by the rule of budget.py, whose cost model is measured from the recent ticks. Each
prediction says what every object got (``steps``) and the plan (``budget``).

Thread-safe: one lock around the buffers; the prediction itself runs outside it.
"""
from __future__ import annotations

import threading
import time
from dataclasses import dataclass, field

import numpy as np

from .budget import StepBudget
from .errors import InputError
from .featurize import check_headings
from .plausibility import MAX_SPEED_MPS
from .predictor import Predictor, TrackPrediction
from .resample import FULL, SHORT, TOO_SHORT, resample_tracks

_EPS_S = 1e-9


@dataclass
class _Track:
    """One object's recent observations (an id switch replaces it with a new one)."""
    t: list = field(default_factory=list)
    x: list = field(default_factory=list)
    y: list = field(default_factory=list)
    heading: list = field(default_factory=list)
    lane: list = field(default_factory=list)


@dataclass
class ScenePrediction:
    """Every object present at ``t_s``: ``ids`` [P] and ``status`` [P] ("full", "short",
    "too_short"); ``tracks`` holds the predictions of the predicted ones (tracks.vehicle_ids
    are the caller's ids) or None when none could be predicted; ``events`` the id switches and
    re-appearances seen since the previous predict; ``steps`` [P] the reverse steps each object
    got (-1: not predicted; 0: its coarse samples); ``budget`` the tick's plan (None without a
    budget): budget_ms, planned_ms (None before anything was measured), priority (objects with
    the full tau by rule), tau."""
    t_s: float
    ids: np.ndarray
    status: np.ndarray
    history_s: np.ndarray
    tracks: TrackPrediction | None
    events: list
    steps: np.ndarray | None = None
    budget: dict | None = None

    def of(self, obj_id) -> dict:
        """One object's status and, when predicted, its trajectories [K, 25, 2] in the caller's frame."""
        hit = np.flatnonzero(self.ids == obj_id)
        if not hit.size:
            raise InputError(f"object {obj_id!r} is not present at t = {self.t_s:.3f} s; present: {self.ids.tolist()}")
        i = int(hit[0])
        out = {"id": obj_id, "status": str(self.status[i]), "history_s": float(self.history_s[i])}
        if self.steps is not None:
            out["steps"] = int(self.steps[i])
        if self.tracks is not None and self.status[i] != TOO_SHORT:
            j = int(np.flatnonzero(self.tracks.vehicle_ids == obj_id)[0])
            out["trajectories_xy"] = self.tracks.trajectories_xy[j]
            kin = self.tracks.prediction.kinematic
            out["kinematic"] = 0 if kin is None else int(kin[j])  # its last ones: turning-history rollouts
            lp = self.tracks.prediction.lane_path_samples
            out["lane_path_samples"] = 0 if lp is None else int(lp[j])  # its last ones: along its lane paths
        return out


def _column(name, v, n, dtype):
    a = np.asarray(v, dtype=dtype)
    if a.shape != (n,):
        raise InputError(f"{name} has shape {a.shape}; expected ({n},) like ids")
    return a


class ScenePredictor:
    """See the module docstring. ``predictor``: a Predictor to use (else one is built from
    ``bundle_dir`` and ``predictor_kwargs``); its ``max_gap_s`` / ``min_history_s`` are the
    resampling limits. ``budget_ms``: the per-tick budget (None: every object gets the full
    tau), ``near_m``: the ego distance within which an object has priority, ``budget_margin``:
    the share of the budget kept spare (budget.py)."""

    def __init__(self, bundle_dir=None, predictor: Predictor | None = None, forget_after_s: float = 2.0,
                 max_speed_mps: float = MAX_SPEED_MPS, budget_ms: float | None = None, near_m: float = 30.0,
                 budget_margin: float = 0.1, **predictor_kwargs):
        if predictor is None:
            from . import default_bundle
            predictor = Predictor(bundle_dir if bundle_dir is not None else default_bundle(), **predictor_kwargs)
        elif bundle_dir is not None or predictor_kwargs:
            raise InputError("give either predictor= or bundle_dir / Predictor arguments, not both")
        self.predictor = predictor
        self.rule = predictor.resample_rule()
        if not forget_after_s >= self.rule.max_gap_s:
            raise InputError(f"forget_after_s={forget_after_s!r}; expected at least max_gap_s = {self.rule.max_gap_s} s")
        if not max_speed_mps > 0:
            raise InputError(f"max_speed_mps={max_speed_mps!r}; expected > 0")
        self.forget_after_s, self.max_speed_mps = float(forget_after_s), float(max_speed_mps)
        # observations kept per object: the history span + the gap a dropout may bridge
        self.window_s = (self.rule.num_steps - 1) * self.rule.dt_s + self.rule.max_gap_s
        self._tracks: dict = {}
        self._last_t: float | None = None
        self._events: list = []
        self._lock = threading.Lock()
        self.budget = None if budget_ms is None else StepBudget(budget_ms, predictor.steps, near_m, budget_margin)
        self._update_ms = 0.0  # update() time since the last predict (part of the tick)

    @property
    def last_update_s(self) -> float | None:
        return self._last_t

    def __len__(self) -> int:
        return len(self._tracks)

    def update(self, t_s: float, ids, x_m, y_m, heading_rad=None, lane=None) -> None:
        """One object list at time ``t_s`` (seconds, non-decreasing over calls): ids [N]
        (unique), x_m / y_m [N] in any planar frame (metres), optional heading_rad [N] (NaN:
        none) and lane [N] (< 0: none)."""
        t0 = time.perf_counter()
        try:
            self._update(t_s, ids, x_m, y_m, heading_rad, lane)
        finally:
            self._update_ms += (time.perf_counter() - t0) * 1e3

    def _update(self, t_s, ids, x_m, y_m, heading_rad, lane) -> None:
        if isinstance(t_s, bool) or not isinstance(t_s, (int, float, np.integer, np.floating)) or not np.isfinite(t_s):
            raise InputError(f"t_s={t_s!r}; expected a finite time in seconds")
        t_s = float(t_s)
        ids_a = np.asarray(ids)
        if ids_a.ndim != 1 or not np.issubdtype(ids_a.dtype, np.integer):
            raise InputError(f"ids: expected a 1-D array of integer object ids, got {ids_a.dtype} of shape {ids_a.shape}")
        n = ids_a.shape[0]
        x = _column("x_m", x_m, n, np.float64)
        y = _column("y_m", y_m, n, np.float64)
        hd = np.full(n, np.nan) if heading_rad is None else _column("heading_rad", heading_rad, n, np.float64)
        ln = np.full(n, -1, np.int64) if lane is None else _column("lane", lane, n, np.int64)
        for name, v in (("x_m", x), ("y_m", y)):
            if not np.all(np.isfinite(v)):
                i = int(np.flatnonzero(~np.isfinite(v))[0])
                raise InputError(f"{name}[{i}] = {v[i]} (object {int(ids_a[i])}) is not finite")
        check_headings(hd)
        uniq, counts = np.unique(ids_a, return_counts=True)
        if np.any(counts > 1):
            raise InputError(f"ids {uniq[counts > 1].tolist()} appear more than once in the list at t = {t_s:.3f} s; "
                             "expected each object once")
        with self._lock:
            if self._last_t is not None and t_s < self._last_t - _EPS_S:
                raise InputError(f"t_s={t_s:.6f} goes back from the last update at {self._last_t:.6f}; "
                                 "expected non-decreasing times")
            # implied speeds of the objects seen before (nothing is changed yet)
            jumps, speeds = [], []
            for i, oid in enumerate(ids_a.tolist()):
                tr = self._tracks.get(oid)
                if tr is None or not tr.t:
                    continue
                dt = t_s - tr.t[-1]
                if dt <= _EPS_S:
                    if dt > -_EPS_S and (x[i], y[i]) != (tr.x[-1], tr.y[-1]):
                        raise InputError(f"object {oid} at t = {t_s:.6f} s again with another position; "
                                         "expected one observation per object and time")
                    continue
                if dt > self.rule.max_gap_s:
                    continue  # a re-appearance after a long gap: a new track below
                v = float(np.hypot(x[i] - tr.x[-1], y[i] - tr.y[-1]) / dt)
                speeds.append(v)
                if v > self.max_speed_mps:
                    jumps.append((oid, v))
            if len(speeds) >= 3 and len(jumps) > len(speeds) / 2:
                med = float(np.median(speeds))
                raise InputError(f"{len(jumps)} of {len(speeds)} objects move faster than {self.max_speed_mps:g} m/s "
                                 f"since their last observation (median {med:.1f} m/s): expected metres and seconds "
                                 "(feet? milliseconds?)")
            jumped = {oid for oid, _ in jumps}
            for i, oid in enumerate(ids_a.tolist()):
                tr = self._tracks.get(oid)
                if tr is not None and tr.t and abs(t_s - tr.t[-1]) <= _EPS_S:
                    continue  # the same observation again
                if tr is not None and tr.t and (oid in jumped or t_s - tr.t[-1] > self.rule.max_gap_s):
                    why = "id switch (jump)" if oid in jumped else "reappeared after a gap"
                    self._events.append({"t_s": t_s, "id": oid, "event": why})
                    tr = None
                if tr is None:
                    tr = self._tracks[oid] = _Track()
                tr.t.append(t_s)
                tr.x.append(float(x[i]))
                tr.y.append(float(y[i]))
                tr.heading.append(float(hd[i]))
                tr.lane.append(int(ln[i]))
            self._last_t = t_s if self._last_t is None else max(self._last_t, t_s)
            self._trim()

    def _trim(self) -> None:
        """Forget objects unseen for forget_after_s; keep each track's last window_s."""
        now = self._last_t
        for oid in [o for o, tr in self._tracks.items() if now - tr.t[-1] > self.forget_after_s]:
            del self._tracks[oid]
        for tr in self._tracks.values():
            cut = 0
            while cut < len(tr.t) - 2 and tr.t[cut + 1] < now - self.window_s:
                cut += 1
            if cut:
                for name in ("t", "x", "y", "heading", "lane"):
                    del getattr(tr, name)[:cut]

    def predict(self, t_s: float | None = None, seed: int | None = None, ego_xy=None,
                priority_ids=None, lane_paths=None) -> ScenePrediction:
        """Predictions for every object present at ``t_s`` (default: the latest update; at most
        ``max_gap_s`` before it). With a budget: ``ego_xy`` (x, y in the updates' frame) and
        ``priority_ids`` say which objects get the full tau (budget.py). ``lane_paths``: {object id:
        [polylines [P, 2] in the updates' frame]} of the lanes it can drive along (lane_paths.py), or
        a function of the targets' frames (Predictor.predict_tracks')."""
        t0 = time.perf_counter()
        with self._lock:
            update_ms, self._update_ms = self._update_ms, 0.0
            if self._last_t is None:
                raise InputError("no object list yet: call update() first")
            now = self._last_t if t_s is None else float(t_s)
            if not (np.isfinite(now) and self._last_t - self.rule.max_gap_s - _EPS_S <= now <= self._last_t + _EPS_S):
                raise InputError(f"t_s={t_s!r}; expected a time within {self.rule.max_gap_s:g} s before the "
                                 f"latest update ({self._last_t:.3f} s)")
            ids, cols = [], {k: [] for k in ("t", "x", "y", "heading", "lane")}
            for oid, tr in self._tracks.items():
                ids.append(np.full(len(tr.t), oid, np.int64))
                for k in cols:
                    cols[k].append(np.asarray(getattr(tr, k)))
            events, self._events = self._events, []
        arr = {k: np.concatenate(v) for k, v in cols.items()}
        vid = np.concatenate(ids)
        heading = arr["heading"] if np.any(~np.isnan(arr["heading"])) else None
        lane = arr["lane"] if np.any(arr["lane"] >= 0) else None
        r = resample_tracks(vid, arr["t"], arr["x"], arr["y"], lane, heading, now, self.rule)
        tracks, plan = None, []
        steps = np.full(r.present_ids.size, -1, np.int64)
        bud = self.budget
        if np.any(r.status != TOO_SHORT):  # targets in ascending id order: target i draws from (seed, i)
            def budgeted(ids_, xy):
                plan.append(bud.plan(ids_, xy, ego_xy, priority_ids))
                return plan[0].steps
            kw = {"steps": budgeted} if bud is not None else {}
            if lane_paths is not None:  # (a predictor of an older runtime, as the benchmarks run it, has none)
                kw["lane_paths"] = lane_paths
            tracks = self.predictor.predict_resampled(r, with_lanes=lane is not None, with_headings=heading is not None,
                                                      seed=seed, **kw)
            pos = {int(v): i for i, v in enumerate(r.present_ids)}
            got = getattr(tracks.prediction, "steps", None)  # (a predictor without per-target steps: its tau)
            steps[[pos[int(v)] for v in tracks.vehicle_ids]] = self.predictor.steps if got is None else got
        info = None
        if bud is not None:
            tick_ms = (time.perf_counter() - t0) * 1e3 + update_ms
            if tracks is not None:
                t = tracks.prediction.timing
                bud.record(tracks.vehicle_ids.size, t["target_steps"], tick_ms, t["steps_ms"])
            info = {"budget_ms": bud.budget_ms, "tau": bud.tau, "planned_ms": plan[0].planned_ms if plan else None,
                    "priority": plan[0].priority if plan else 0}
        return ScenePrediction(t_s=now, ids=r.present_ids, status=r.status.astype(str), history_s=r.history_s,
                               tracks=tracks, events=events, steps=steps, budget=info)


__all__ = ["ScenePredictor", "ScenePrediction", "FULL", "SHORT", "TOO_SHORT"]
