"""A scene's per-tick budget (budget.py): the numbered rule on a measured cost model, and
ScenePredictor reporting what each object got."""
from __future__ import annotations

import numpy as np
import pytest

from c2ftp_runtime import DEFAULT_BUNDLE, InputError, Predictor, ScenePredictor
from c2ftp_runtime.budget import StepBudget


def drive(sp, ids, t1=3.0, dt=0.1, gap_x=4.0):
    """Objects side by side (gap_x m apart) at 10 m/s along y from 0 to t1."""
    ids = np.asarray(ids)
    for t in np.round(np.arange(0.0, t1 + 1e-9, dt), 6):
        sp.update(float(t), ids, gap_x * np.arange(ids.size), 10.0 * t + np.zeros(ids.size))


def test_nothing_measured_gives_the_priority_the_full_tau_and_the_rest_one_step():
    b = StepBudget(30.0, tau=10, near_m=5.0)
    p = b.plan(np.arange(5), np.array([[0, 0], [0, 3], [0, 9], [0, 40], [4, 0.0]]), ego_xy=(0.0, 0.0))
    assert p.steps.tolist() == [10, 10, 1, 1, 10] and p.planned_ms is None and p.priority == 3
    assert b.plan(np.arange(2), np.zeros((2, 2))).steps.tolist() == [1, 1]  # no ego: one step each
    assert StepBudget(30.0, tau=0).plan(np.arange(2), np.zeros((2, 2))).steps.tolist() == [0, 0]


def test_priority_first_then_the_rest_share_nearest_first():
    b = StepBudget(20.0, tau=10, near_m=5.0, margin=0.0)
    b.record(targets=10, target_steps=100, tick_ms=30.0, steps_ms=20.0)  # 1 ms / target, 0.2 ms / step
    assert b.costs() == (pytest.approx(1.0), pytest.approx(0.2))
    ids = np.array([7, 3, 5, 9, 1, 2])
    xy = np.array([[0, 1], [0, 50], [0, 20], [0, 10], [0, 30], [0, 40.0]])
    p = b.plan(ids, xy, ego_xy=(0.0, 0.0), priority_ids=[2])
    # (20 - 6 * 1) / 0.2 = 70 target-steps; 7 (near) and 2 (marked) take 20; 50 for 4 others: 12 each -> 10 (tau)
    assert p.steps.tolist() == [10, 10, 10, 10, 10, 10] and p.priority == 2
    b = StepBudget(12.0, tau=10, near_m=5.0, margin=0.0)
    b.record(10, 100, 30.0, 20.0)
    p = b.plan(ids, xy, ego_xy=(0.0, 0.0), priority_ids=[2])
    # (12 - 6) / 0.2 = 30; priority 20; 10 left for 4: 2 each, the 2 nearest (9 at 10 m, 5 at 20 m) one more
    assert dict(zip(ids.tolist(), p.steps.tolist())) == {7: 10, 2: 10, 9: 3, 5: 3, 1: 2, 3: 2}
    assert p.planned_ms == pytest.approx(6 * 1.0 + 0.2 * 30)
    b = StepBudget(5.0, tau=10, margin=0.0)
    b.record(10, 100, 30.0, 20.0)
    p = b.plan(ids, xy, priority_ids=[3])  # over budget already: the marked one still gets tau, the rest 0
    assert dict(zip(ids.tolist(), p.steps.tolist())) == {3: 10, 7: 0, 5: 0, 9: 0, 1: 0, 2: 0}


def test_without_an_ego_the_rest_share_by_id():
    b = StepBudget(10.0, tau=4, margin=0.0)
    b.record(4, 16, 8.0, 4.0)  # 1 ms / target, 0.25 ms / step
    p = b.plan(np.array([30, 10, 20]), np.zeros((3, 2)))  # (10 - 3) / 0.25 = 28: 9 each -> 4 (tau)
    assert p.steps.tolist() == [4, 4, 4]
    b = StepBudget(5.0, tau=4, margin=0.0)
    b.record(4, 16, 8.0, 4.0)
    p = b.plan(np.array([30, 10, 20]), np.zeros((3, 2)))  # (5 - 3) / 0.25 = 8: 2 each, 2 left: ids 10, 20
    assert p.steps.tolist() == [2, 3, 3]


@pytest.mark.parametrize("kw", [dict(budget_ms=0), dict(budget_ms=float("nan")), dict(budget_ms=10, near_m=-1),
                                dict(budget_ms=10, margin=1.0)])
def test_bad_budgets_are_refused(kw):
    with pytest.raises(InputError):
        StepBudget(tau=10, **kw)


def test_scene_predictor_reports_each_objects_steps_within_its_budget():
    p = Predictor(DEFAULT_BUNDLE, steps=4, k=3, threads=1)
    sp = ScenePredictor(predictor=p, budget_ms=1e-3, near_m=5.0)  # nothing but the priority can be afforded
    drive(sp, [1, 2, 3, 4])
    first = sp.predict(ego_xy=(0.0, 30.0))
    assert first.steps.tolist() == [4, 4, 1, 1] and first.budget["planned_ms"] is None  # rule 6
    sp.update(3.1, [1, 2, 3, 4], [0.0, 4.0, 8.0, 12.0], [31.0] * 4)
    out = sp.predict(ego_xy=(0.0, 31.0), priority_ids=[4])
    assert out.steps.tolist() == [4, 4, 0, 4]  # 1 and 2 within 5 m of the ego, 4 marked, 3 left at tau 0
    assert out.of(3)["steps"] == 0 and out.budget["priority"] == 3 and out.budget["planned_ms"] > 0
    pr = out.tracks.prediction
    assert np.array_equal(pr.trajectories[2], pr.coarse_samples[2])
    assert not np.array_equal(pr.trajectories[0], pr.coarse_samples[0])
    plain = ScenePredictor(predictor=p)
    drive(plain, [1, 2])
    got = plain.predict()
    assert got.budget is None and got.steps.tolist() == [4, 4]
