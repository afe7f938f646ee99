"""A scene's per-tick budget: which objects get the full reverse steps, which fewer.

The rule (ScenePredictor(budget_ms=...), applied at every predict):

1. Every object predicted this tick gets at least its coarse samples (tau = 0): that part of
   the tick (the coarse and context graphs, sampling, resampling, featurizing, the updates
   since the last tick) is paid whatever the budget.
2. Priority objects get the full tau: those the caller marks (``priority_ids``) and those
   within ``near_m`` of the ego position it gives (``ego_xy``, the caller's frame), whatever
   the budget.
3. The cost model, measured from the recent ticks themselves (the median over the last
   ``window`` ticks): ms per target for part 1 (that part of each tick / its targets) and ms
   per target-step (the reverse loop's wall time / the sum of its targets' steps).
4. The target-steps the budget affords: (budget_ms * (1 - margin) - ms per target * targets)
   / ms per target-step; the priority objects' full tau comes out of it first.
5. The other objects share what is left evenly, nearest to the ego first (by id without an
   ego): each gets floor(left / their number) steps (at most tau), the nearest ones one more
   while some is left; down to 0 (their coarse samples).
6. Before any tick was measured, the priority objects get the full tau and the others one step:
   that tick seeds both parts of the model at little cost (a first tick at the full tau for
   everyone was the slowest of a dense replay, ~2 x the budget).

The steps each object got are in ScenePrediction.steps (and the plan in .budget).
"""
from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np

from .errors import InputError


@dataclass
class Plan:
    steps: np.ndarray  # [B] int64, per target
    planned_ms: float | None  # the model's tick cost for these steps (None: nothing measured yet)
    priority: int  # targets with the full tau by rule 2


class StepBudget:
    """The rule of the module docstring, with its measured cost model."""

    def __init__(self, budget_ms: float, tau: int, near_m: float = 30.0, margin: float = 0.1, window: int = 10):
        if not (np.isfinite(budget_ms) and budget_ms > 0):
            raise InputError(f"budget_ms={budget_ms!r}; expected a finite number of milliseconds > 0")
        if not (np.isfinite(near_m) and near_m >= 0):
            raise InputError(f"near_m={near_m!r}; expected metres >= 0")
        if not 0 <= margin < 1:
            raise InputError(f"margin={margin!r}; expected 0 <= margin < 1 (a share of the budget kept spare)")
        self.budget_ms, self.tau, self.near_m, self.margin = float(budget_ms), int(tau), float(near_m), float(margin)
        self._per_target: deque = deque(maxlen=int(window))
        self._per_step: deque = deque(maxlen=int(window))

    @property
    def measured(self) -> bool:
        return bool(self._per_target) and bool(self._per_step)

    def costs(self) -> tuple[float, float]:
        """(ms per target of rule 1, ms per target-step), medians of the recent ticks."""
        return float(np.median(self._per_target)), float(np.median(self._per_step))

    def record(self, targets: int, target_steps: float, tick_ms: float, steps_ms: float) -> None:
        """One tick: its targets, sum of steps, its whole time and its reverse loop's time (ms)."""
        if targets > 0:
            self._per_target.append(max(0.0, tick_ms - steps_ms) / targets)
        if target_steps > 0:
            self._per_step.append(steps_ms / target_steps)

    def plan(self, ids: np.ndarray, xy: np.ndarray, ego_xy=None, priority_ids=None) -> Plan:
        """Steps for targets ``ids`` at positions ``xy`` [B, 2] (the caller's frame)."""
        b = ids.size
        prio = np.zeros(b, bool)
        if priority_ids is not None:
            prio |= np.isin(ids, np.asarray(priority_ids))
        dist = None
        if ego_xy is not None:
            e = np.asarray(ego_xy, dtype=np.float64)
            if e.shape != (2,) or not np.all(np.isfinite(e)):
                raise InputError(f"ego_xy={ego_xy!r}; expected a finite (x, y) in the caller's frame")
            dist = np.hypot(xy[:, 0] - e[0], xy[:, 1] - e[1])
            prio |= dist <= self.near_m
        steps = np.full(b, self.tau, np.int64)
        if not self.measured:  # rule 6
            steps[~prio] = min(1, self.tau)
            return Plan(steps=steps, planned_ms=None, priority=int(prio.sum()))
        per_target, per_step = self.costs()
        afford = (self.budget_ms * (1.0 - self.margin) - per_target * b) / max(per_step, 1e-9)  # rule 4
        left = max(0, int(np.floor(afford)) - int(prio.sum()) * self.tau)
        rest = np.flatnonzero(~prio)
        if rest.size:
            order = rest[np.lexsort((ids[rest], dist[rest]))] if dist is not None else rest[np.argsort(ids[rest])]
            each = min(self.tau, left // rest.size)  # rule 5
            steps[order] = each
            if each < self.tau:
                steps[order[:left - each * rest.size]] += 1
        planned = per_target * b + per_step * float(steps.sum())
        return Plan(steps=steps, planned_ms=planned, priority=int(prio.sum()))
