"""ScenePredictor's rules one by one (c2ftp_runtime/scene.py) on object lists built by hand:
the constructor's choices and refusals, each refusal of update() with what it names, the
speed rule that tells an id switch from feet (its counts at their bounds), repeats at the same
time, forgetting, the window kept, and ScenePrediction.of. Torch-free."""
from __future__ import annotations

import numpy as np
import pytest

from c2ftp_runtime import DEFAULT_BUNDLE, InputError, Predictor, ScenePredictor


@pytest.fixture(scope="module")
def predictor():
    return Predictor(DEFAULT_BUNDLE, steps=3, seed=1)


def drive(sp, ids, t0=0.0, t1=3.0, dt=0.1, lane=None, gap_x=4.0):
    """Objects side by side (gap_x m apart) at 10 m/s along y from t0 to t1."""
    ids = np.asarray(ids)
    for t in np.round(np.arange(t0, t1 + 1e-9, dt), 6):
        sp.update(float(t), ids, gap_x * np.arange(ids.size), 10.0 * t + np.zeros(ids.size), lane=lane)


# --- construction ---------------------------------------------------------------------------

def test_built_from_the_default_bundle_or_the_one_given_with_its_arguments(tmp_path):
    assert ScenePredictor().predictor.bundle_dir == DEFAULT_BUNDLE
    sp = ScenePredictor(DEFAULT_BUNDLE, steps=15, seed=4)
    assert sp.predictor.steps == 15 and sp.predictor.seed == 4 and sp.predictor.bundle_dir == DEFAULT_BUNDLE


def test_predictor_and_bundle_arguments_together_are_refused(predictor):
    for kw in (dict(bundle_dir=DEFAULT_BUNDLE), dict(steps=3)):
        with pytest.raises(InputError, match="give either predictor= or bundle_dir / Predictor arguments, not both"):
            ScenePredictor(predictor=predictor, **kw)


def test_forget_after_and_max_speed_bounds(predictor):
    gap = predictor.resample_rule().max_gap_s
    ScenePredictor(predictor=predictor, forget_after_s=gap)  # on the bound
    with pytest.raises(InputError, match=rf"forget_after_s=0.4; expected at least max_gap_s = {gap} s"):
        ScenePredictor(predictor=predictor, forget_after_s=0.4)
    ScenePredictor(predictor=predictor, max_speed_mps=0.5)
    for bad in (0.0, -1.0):
        with pytest.raises(InputError, match=rf"max_speed_mps={bad}; expected > 0"):
            ScenePredictor(predictor=predictor, max_speed_mps=bad)


def test_the_window_kept_is_the_history_span_plus_the_gap(predictor):
    sp = ScenePredictor(predictor=predictor)
    r = predictor.resample_rule()
    assert sp.window_s == pytest.approx((r.num_steps - 1) * r.dt_s + r.max_gap_s) == pytest.approx(3.5)
    drive(sp, [1], t0=0.0, t1=10.0)
    t = np.asarray(sp._tracks[1].t)
    # kept: the window from now - 3.5 s (6.5) and the one observation before it (to interpolate from)
    assert t[0] == pytest.approx(6.4) and t[1] == pytest.approx(6.5) and t[-1] == pytest.approx(10.0)


# --- update's refusals ------------------------------------------------------------------------

@pytest.mark.parametrize("t,match", [(True, "t_s=True; expected a finite time"), ("1.0", "t_s='1.0'"),
                                     (float("nan"), "t_s=nan"), (float("inf"), "t_s=inf")])
def test_bad_times_are_refused(predictor, t, match):
    with pytest.raises(InputError, match=match):
        ScenePredictor(predictor=predictor).update(t, [1], [0.0], [0.0])


def test_bad_ids_and_columns_are_refused_naming_them(predictor):
    sp = ScenePredictor(predictor=predictor)
    with pytest.raises(InputError, match=r"ids: expected a 1-D array of integer object ids, got float64 of shape \(2,\)"):
        sp.update(0.0, [1.0, 2.0], [0, 0], [0, 0])
    with pytest.raises(InputError, match=r"got int64 of shape \(1, 2\)"):
        sp.update(0.0, [[1, 2]], [0, 0], [0, 0])
    for name, kw in (("x_m", dict(x_m=[0.0])), ("y_m", dict(y_m=[0.0])), ("heading_rad", dict(heading_rad=[0.0])),
                     ("lane", dict(lane=[1]))):
        cols = dict(x_m=[0.0, 1.0], y_m=[0.0, 1.0])
        cols.update(kw)
        with pytest.raises(InputError, match=rf"^{name} has shape \(1,\); expected \(2,\) like ids"):
            sp.update(0.0, [1, 2], **cols)
    with pytest.raises(InputError, match=r"y_m\[1\] = nan \(object 7\) is not finite"):
        sp.update(0.0, [3, 7], [0.0, 1.0], [0.0, np.nan])
    with pytest.raises(InputError, match=r"ids \[5\] appear more than once in the list at t = 0.000 s"):
        sp.update(0.0, [5, 5, 6, 8], [0, 1, 2, 3], [0, 0, 0, 0])
    assert len(sp) == 0 and sp.last_update_s is None  # nothing was kept


def test_time_may_repeat_but_not_go_back(predictor):
    sp = ScenePredictor(predictor=predictor)
    sp.update(1.0, [1], [0.0], [0.0])
    sp.update(1.0, [2], [4.0], [0.0])  # another list at the same time: accepted
    assert len(sp) == 2
    with pytest.raises(InputError, match=r"t_s=0.999000 goes back from the last update at 1.000000"):
        sp.update(0.999, [1], [0.0], [0.0])


def test_the_same_observation_again_is_ignored_another_position_refused(predictor):
    sp = ScenePredictor(predictor=predictor)
    sp.update(1.0, [1, 2], [0.0, 4.0], [0.0, 0.0])
    sp.update(1.0, [1, 2], [0.0, 4.0], [0.0, 0.0])
    assert len(sp._tracks[1].t) == 1
    for x, y in ((0.5, 0.0), (0.0, 0.5)):
        with pytest.raises(InputError, match=r"object 1 at t = 1.000000 s again with another position"):
            sp.update(1.0, [2, 1], [4.0, x], [0.0, y])
    sp.update(1.1, [1, 2], [0.0, 4.0], [1.0, 1.0])
    sp.update(1.1, [3, 1], [8.0, 0.0], [0.0, 1.0])  # object 1 repeated after a new one
    assert len(sp._tracks[1].t) == 2


# --- the speed rule ------------------------------------------------------------------------------

def lists(sp, n, jumpers, speed=200.0):
    """n objects at 0 and, 0.5 s later, the first ``jumpers`` of them ``speed`` x 0.5 m on."""
    ids = np.arange(n)
    sp.update(0.0, ids, 4.0 * ids, np.zeros(n))
    y = np.where(ids < jumpers, speed * 0.5, 1.0)
    sp.update(0.5, ids, 4.0 * ids, y)


def test_most_objects_jumping_is_refused_as_units(predictor):
    with pytest.raises(InputError, match=r"2 of 3 objects move faster than 90 m/s since their last observation "
                                         r"\(median 200.0 m/s\)"):
        lists(ScenePredictor(predictor=predictor), 3, 2)


@pytest.mark.parametrize("n,jumpers", [(4, 2), (6, 3), (2, 2)])
def test_up_to_half_jumping_or_fewer_than_three_objects_are_id_switches(predictor, n, jumpers):
    sp = ScenePredictor(predictor=predictor)
    lists(sp, n, jumpers)
    ev = sp.predict().events
    assert sorted(e["id"] for e in ev) == list(range(jumpers)) and {e["event"] for e in ev} == {"id switch (jump)"}
    assert all(len(sp._tracks[i].t) == 1 for i in range(jumpers))  # a new track each
    assert all(len(sp._tracks[i].t) == 2 for i in range(jumpers, n))


def test_exactly_the_speed_limit_is_no_jump(predictor):
    sp = ScenePredictor(predictor=predictor)
    lists(sp, 3, 3, speed=90.0)
    assert sp._events == [] and all(len(sp._tracks[i].t) == 2 for i in range(3))


def test_the_speed_rule_reads_every_object_after_a_new_or_repeated_one(predictor):
    sp = ScenePredictor(predictor=predictor)
    sp.update(0.0, [1, 2], [0.0, 4.0], [0.0, 0.0])
    sp.update(0.5, [9, 1, 2], [8.0, 0.0, 4.0], [0.0, 100.0, 1.0])  # a new object first, then a jump
    assert [e["id"] for e in sp.predict().events] == [1]


def test_a_reappearance_exactly_max_gap_later_is_judged_by_its_speed(predictor):
    sp = ScenePredictor(predictor=predictor)
    gap = predictor.resample_rule().max_gap_s
    sp.update(0.0, [1], [0.0], [0.0])
    sp.update(gap, [1], [0.0], [100.0])  # exactly max_gap later, 200 m/s: a jump
    assert [e["event"] for e in sp.predict().events] == ["id switch (jump)"]
    sp.update(gap + 0.51, [1], [0.0], [100.5])  # more than max_gap later: a re-appearance
    assert [e["event"] for e in sp.predict().events] == ["reappeared after a gap"]


# --- forgetting, predicting ------------------------------------------------------------------------

def test_objects_are_forgotten_after_forget_after_s(predictor):
    sp = ScenePredictor(predictor=predictor, forget_after_s=1.0)
    sp.update(0.0, [1, 2], [0.0, 4.0], [0.0, 0.0])
    sp.update(1.0, [2], [4.0], [1.0])  # 1 unseen for exactly 1.0 s: kept
    assert len(sp) == 2
    sp.update(1.1, [2], [4.0], [2.0])
    assert len(sp) == 1 and 1 not in sp._tracks


def test_predict_at_an_earlier_time_and_the_lanes_given(predictor):
    sp = ScenePredictor(predictor=predictor)
    drive(sp, [1, 2, 3], lane=np.array([1, 1, 1]))  # 4 m apart, yet one lane by its ids
    out = sp.predict(t_s=2.8, seed=0)
    assert out.t_s == 2.8 and out.status.tolist() == ["short"] * 3
    with pytest.raises(InputError, match=r"t_s=2.4; expected a time within 0.5 s before the latest update \(3.000 s\)"):
        sp.predict(t_s=2.4)
    # lanes decide which neighbour sits in which column: without them (or all -1) the columns
    # come from the 4 m offsets, and the prediction differs
    plain = ScenePredictor(predictor=predictor)
    drive(plain, [1, 2, 3])
    minus = ScenePredictor(predictor=predictor)
    drive(minus, [1, 2, 3], lane=np.array([-1, -1, -1]))
    a, b, c = (s.predict(seed=0).tracks.trajectories_xy for s in (sp, plain, minus))
    assert np.array_equal(b, c) and not np.allclose(a, b)


def test_of_gives_each_objects_own_trajectories_and_status(predictor):
    sp = ScenePredictor(predictor=predictor)
    drive(sp, [4, 7], gap_x=20.0)
    sp.update(3.1, [4, 7, 9], [0.0, 20.0, 40.0], [31.0, 31.0, 0.0])  # 9: one observation, too short
    out = sp.predict(seed=0)
    for oid in (4, 7):
        got = out.of(oid)
        j = int(np.flatnonzero(out.tracks.vehicle_ids == oid)[0])
        assert got["status"] == "full" and np.array_equal(got["trajectories_xy"], out.tracks.trajectories_xy[j])
    assert not np.allclose(out.of(4)["trajectories_xy"], out.of(7)["trajectories_xy"])
    nine = out.of(9)
    assert nine == {"id": 9, "status": "too_short", "history_s": 0.0, "steps": -1}
    with pytest.raises(InputError, match=r"object 5 is not present at t = 3.100 s; present: \[4, 7, 9\]"):
        out.of(5)


def test_default_forgetting_is_after_two_seconds(predictor):
    sp = ScenePredictor(predictor=predictor)
    sp.update(0.0, [1, 2], [0.0, 4.0], [0.0, 0.0])
    sp.update(1.95, [2], [4.0], [1.0])
    assert len(sp) == 2
    sp.update(2.05, [2], [4.0], [2.0])
    assert len(sp) == 1


def test_nothing_predictable_gives_no_tracks_and_the_latest_time(predictor):
    sp = ScenePredictor(predictor=predictor)
    sp.update(0.0, [1, 2], [0.0, 4.0], [0.0, 0.0])
    sp.update(0.1, [1, 2], [0.0, 4.0], [1.0, 1.0])
    out = sp.predict()
    assert out.tracks is None and out.t_s == 0.1 and out.status.tolist() == ["too_short"] * 2
    assert out.of(1) == {"id": 1, "status": "too_short", "history_s": 0.0, "steps": -1}  # in grid steps: none yet


def test_predict_time_bounds_are_max_gap_before_the_latest_update_and_it(predictor):
    sp = ScenePredictor(predictor=predictor)
    drive(sp, [1, 2])
    gap = predictor.resample_rule().max_gap_s
    assert sp.predict(t_s=3.0 - gap).t_s == pytest.approx(3.0 - gap) and sp.predict(t_s=3.0).t_s == 3.0
    for bad in (3.0 - gap - 0.01, 3.01, float("nan")):
        with pytest.raises(InputError, match=r"expected a time within 0.5 s before the latest update"):
            sp.predict(t_s=bad)
    with pytest.raises(InputError, match=r"no object list yet: call update\(\) first"):
        ScenePredictor(predictor=predictor).predict()


def test_headings_and_lane_zero_reach_the_prediction_and_seeds_the_draws(predictor):
    def run(**kw):
        sp = ScenePredictor(predictor=predictor)
        ids = np.array([1, 2, 3])
        for t in np.round(np.arange(0.0, 3.0 + 1e-9, 0.1), 6):
            sp.update(float(t), ids, 4.0 * np.arange(3), 10.0 * t + np.zeros(3), **kw)
        return sp
    plain = run().predict(seed=0).tracks.trajectories_xy
    nan = run(heading_rad=np.full(3, np.nan)).predict(seed=0).tracks.trajectories_xy
    turned = run(heading_rad=np.full(3, np.pi / 2 + 0.3)).predict(seed=0).tracks.trajectories_xy
    lane0 = run(lane=np.zeros(3, np.int64)).predict(seed=0).tracks.trajectories_xy
    assert np.array_equal(plain, nan)  # all NaN: no headings
    assert not np.allclose(plain, turned)  # the map's heading sets the frame, not the motion
    assert not np.allclose(plain, lane0)  # lane 0 is a lane: one lane for the three
    sp = run()
    a, b, c = (sp.predict(seed=s).tracks.trajectories_xy for s in (0, 0, 1))
    assert np.array_equal(a, b) and not np.allclose(a, c)


def test_a_bundle_directory_given_is_the_one_used(tmp_path):
    import shutil
    b = shutil.copytree(DEFAULT_BUNDLE, tmp_path / "copy")
    assert ScenePredictor(b).predictor.bundle_dir == b


def test_the_predictors_resampling_limits_are_the_scenes():
    """A Predictor with min_history_s 2.0: a 1.5 s track is too short for the scene too."""
    strict = Predictor(DEFAULT_BUNDLE, steps=3, min_history_s=2.0)
    sp = ScenePredictor(predictor=strict)
    drive(sp, [1], t0=1.5, t1=3.0)
    assert sp.predict().status.tolist() == ["too_short"]
    loose = ScenePredictor(predictor=Predictor(DEFAULT_BUNDLE, steps=3))
    drive(loose, [1], t0=1.5, t1=3.0)
    assert loose.predict().status.tolist() == ["short"]


def test_the_trim_keeps_one_observation_before_the_window_whatever_its_index(predictor):
    sp = ScenePredictor(predictor=predictor)
    drive(sp, [1], t0=0.1, t1=10.0)
    t = np.asarray(sp._tracks[1].t)
    assert t[0] == pytest.approx(6.4) and t[1] == pytest.approx(6.5)


def test_every_object_of_a_list_is_read_after_a_repeat_or_a_reappearance(predictor):
    sp = ScenePredictor(predictor=predictor)
    sp.update(0.0, [1, 2], [0.0, 4.0], [0.0, 0.0])
    sp.update(0.0, [1, 3], [0.0, 8.0], [0.0, 0.0])  # 1 repeated first, 3 new after it
    assert sorted(sp._tracks) == [1, 2, 3]
    sp.update(0.4, [2, 3], [4.0, 8.0], [1.0, 1.0])
    sp.update(0.8, [1, 2, 3], [0.0, 4.0, 8.0], [5.0, 2.0, 100.0])  # 1 back after a gap, then 3 jumps
    assert [(e["id"], e["event"]) for e in sp.predict().events] == [(1, "reappeared after a gap"),
                                                                     (3, "id switch (jump)")]
