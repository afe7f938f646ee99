"""Predictor's input checks and track entry points at their edges, on the shipped bundle
(torch-free): the index and type a refusal names, first_target's and t_now's bounds, the
rows' spacing a too-sparse scene is told, the default lanes and headings of
predict_resampled, and the threads each session runs with."""
from __future__ import annotations

import numpy as np
import pytest

from c2ftp_runtime import DEFAULT_BUNDLE, InputError, Predictor, resample_tracks
from c2ftp_runtime.predictor import SEED_MAX, default_threads
from c2ftp_runtime.synthetic import scene_inputs


@pytest.fixture(scope="module")
def predictor():
    return Predictor(DEFAULT_BUNDLE, steps=1, k=2, threads=1)


def test_threads_reach_every_session_and_are_kept():
    # threads = N: N sets of one-thread sessions, one per worker (parallel.py, test_parallel.py)
    p = Predictor(DEFAULT_BUNDLE, steps=1, k=2, threads=2)
    assert p.threads == 2 and len(p.sessions) == 2
    assert (p.coarse, p.context, p.estimator) == p.sessions[0]
    for ss in p.sessions:
        for s in ss:
            o = s.sess.get_session_options()
            assert (o.intra_op_num_threads, o.inter_op_num_threads) == (1, 1)
    assert Predictor(DEFAULT_BUNDLE, steps=1, k=2).threads == default_threads()


def test_a_non_finite_value_is_refused_at_its_index(predictor):
    hist, nbrs, mask = scene_inputs(3, seed=0)
    hist = hist.copy()
    hist[1, 4, 0] = np.nan
    hist[2, 0, 1] = np.inf  # a later one: the first is named
    with pytest.raises(InputError, match=r"hist.*\[1, 4, 0\]"):
        predictor.predict(hist, nbrs, mask)


def test_a_list_is_refused_by_its_type(predictor):
    hist, nbrs, mask = scene_inputs(1, seed=0)
    with pytest.raises(InputError, match=r"hist: expected a numpy array of shape .*, got list"):
        predictor.predict(hist.tolist(), nbrs, mask)


@pytest.mark.parametrize("bad", [-1, SEED_MAX + 1, 1.5, True])
def test_first_target_outside_the_noise_indices_is_refused(predictor, bad):
    hist, nbrs, mask = scene_inputs(1, seed=0)
    with pytest.raises(InputError, match=rf"first_target={bad!r}; expected an integer >= 0 \(the noise index of target 0\)"):
        predictor.predict(hist, nbrs, mask, first_target=bad)


def test_first_target_takes_the_largest_noise_index(predictor):
    hist, nbrs, mask = scene_inputs(1, seed=0)
    assert predictor.predict(hist, nbrs, mask, first_target=SEED_MAX).trajectories.shape == (1, 2, 25, 2)


def _line(n_vehicles=2, dt=0.1, span=3.0, t_end=10.0, lane=True):
    """Vehicles 3.5 m apart side by side at 10 m/s along +y, rows every dt up to t_end."""
    t = np.round(np.arange(t_end - span, t_end + 1e-9, dt), 6)
    rows = {"vehicle_id": np.repeat(np.arange(1, n_vehicles + 1), t.size), "t_s": np.tile(t, n_vehicles),
            "x_m": np.repeat(3.5 * np.arange(n_vehicles), t.size).astype(float), "y_m": np.tile(10.0 * t, n_vehicles)}
    if lane:
        rows["lane"] = np.repeat(np.arange(1, n_vehicles + 1), t.size)
    return rows


def test_t_now_inside_the_tolerance_is_the_latest_row_and_an_earlier_one_is_predicted_from(predictor):
    rows = _line()
    at = predictor.predict_tracks(**rows, t_now=10.0)
    for t in (10.0 + 5e-7, 10.0 + 1e-6):  # within the tolerance, its edge included
        hair = predictor.predict_tracks(**rows, t_now=t)
        np.testing.assert_array_equal(at.prediction.trajectories, hair.prediction.trajectories)
    earlier = predictor.predict_tracks(**rows, t_now=9.0)  # an earlier time is predicted from there
    assert earlier.t_now == pytest.approx(9.0) and at.t_now == pytest.approx(10.0)
    np.testing.assert_allclose(earlier.origin_xy, at.origin_xy - [0.0, 10.0], atol=1e-4)  # 1 s back at 10 m/s
    with pytest.raises(InputError, match=r"t_now=10\.01; expected a finite time at or before the latest row \(10\.000 s\)"):
        predictor.predict_tracks(**rows, t_now=10.01)


def test_too_sparse_rows_are_told_their_spacing(predictor):
    rows = _line(dt=1.0)  # 1 s apart: nothing bridges to a 3 s history with gaps of at most 0.5 s
    with pytest.raises(InputError, match=r"has 3 s of history \(gaps of at most 0\.5 s\); the rows are a median 1 s apart;"):
        predictor.predict_tracks(**rows, max_gap_s=0.5, min_history_s=3.0)
    t1, t2 = np.arange(7.0, 10.5, 1.0), np.arange(4.75, 10.1, 0.75)  # 3 gaps of 1 s, 7 of 0.75 s: the median of all
    with pytest.raises(InputError, match=r"the rows are a median 0\.75 s apart"):
        predictor.predict_tracks(np.r_[np.ones(t1.size), np.full(t2.size, 2)], np.r_[t1, t2],
                                 np.r_[np.zeros(t1.size), np.full(t2.size, 3.5)], np.r_[10 * t1, 10 * t2], max_gap_s=0.5)
    with pytest.raises(InputError) as e:  # one row per vehicle: no spacing to tell
        predictor.predict_tracks([1, 2], [10.0, 10.0], [0.0, 3.5], [100.0, 100.0], min_history_s=3.0)
    assert "apart" not in str(e.value) and "no vehicle present" in str(e.value)


def test_predict_resampled_reads_lanes_and_headings_by_default(predictor):
    """The defaults are with_lanes=True, with_headings=True: the same as naming them, and the
    lanes matter here (two vehicles in one lane by their ids are not side by side)."""
    rows = _line(3)
    rows["lane"] = np.ones_like(rows["lane"])  # 3.5 m apart, one lane by the ids
    rows["heading_rad"] = np.full(rows["t_s"].size, np.pi / 2 + 0.2)
    r = resample_tracks(rows["vehicle_id"], rows["t_s"], rows["x_m"], rows["y_m"], rows["lane"], rows["heading_rad"],
                        rule=predictor.resample_rule())
    default = predictor.predict_resampled(r, seed=1)
    named = predictor.predict_resampled(r, with_lanes=True, with_headings=True, seed=1)
    np.testing.assert_array_equal(default.prediction.trajectories, named.prediction.trajectories)
    no_lanes = predictor.predict_resampled(r, with_lanes=False, with_headings=True, seed=1)
    no_heads = predictor.predict_resampled(r, with_lanes=True, with_headings=False, seed=1)
    assert not np.array_equal(default.hist, no_heads.hist)  # the frames turn with the headings
    assert not np.array_equal(default.prediction.trajectories, no_lanes.prediction.trajectories)


def test_a_graph_that_returns_nan_is_refused_naming_the_targets(monkeypatch):
    """A broken export (a graph giving nan for some inputs, e.g. atan2 at 0 / 0) raises
    BundleError naming the bad targets instead of handing nan trajectories to the caller."""
    from c2ftp_runtime import BundleError
    p = Predictor(DEFAULT_BUNDLE, steps=1, k=2, threads=1)
    hist, nbrs, mask = scene_inputs(5, seed=3)
    real = Predictor._graphs

    def broken(self, *a, **k):
        out, tc, tx = real(self, *a, **k)
        for g, gauss, probs, chi in out:
            gauss[g == 3] = np.nan  # target 3's coarse Gaussians
        return out, tc, tx
    assert np.isfinite(p.predict(hist, nbrs, mask).trajectories).all()
    monkeypatch.setattr(Predictor, "_graphs", broken)
    with pytest.raises(BundleError, match=r"non-finite trajectories for targets \[3\] of 5"):
        p.predict(hist, nbrs, mask)


def test_predict_tracks_reads_each_targets_own_lane_for_the_lane_width(predictor):
    """Three vehicles side by side 12 m apart (feet read as metres), lanes 1-3, ids and lanes
    in different orders, the rows by time: every target against its neighbours implies 12 m
    lanes, refused. The check must read each target's own lane: a wrong lane (e.g. 0 for all)
    makes the rows' widths 0 / 4 / 6 m and lets it pass. At 3.5 m apart the same scene passes."""
    for gap_m, refused in ((12.0, True), (3.5, False)):
        rows = _line(3)
        rows["x_m"] = rows["x_m"] / 3.5 * gap_m
        rows["vehicle_id"] = np.array([30, 10, 20])[rows["vehicle_id"] - 1]  # lanes 1, 2, 3 -> ids 30, 10, 20
        order = np.lexsort((-rows["vehicle_id"], rows["t_s"]))  # by time, ids descending within
        rows = {k: v[order] for k, v in rows.items()}
        if refused:
            with pytest.raises(InputError, match=r"imply lanes 12\.0 m wide"):
                predictor.predict_tracks(**rows)
        else:
            assert predictor.predict_tracks(**rows).vehicle_ids.tolist() == [10, 20, 30]
