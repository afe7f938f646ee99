"""The resampling rule (c2ftp_runtime/resample.py) rule by rule on tracks whose grid rows are
known by construction: straight lines at a constant speed, off the grid by a fixed offset, with
gaps, dropouts and short histories placed at the rule's bounds. Torch-free."""
from __future__ import annotations

import numpy as np
import pytest

from c2ftp_runtime import InputError, ResampleRule, resample_tracks
from c2ftp_runtime.resample import FULL, SHORT, TOO_SHORT, fill_history

NOW = 10.0
GRID = NOW - 0.2 * np.arange(15, -1, -1)  # the 16 grid times, ascending


def line(vid, t, x0=0.0, vx=0.0, y0=0.0, vy=2.0, lane=1, heading=None):
    """Rows of one vehicle at times t moving (x0 + vx (t - NOW), y0 + vy (t - NOW))."""
    t = np.asarray(t, float)
    cols = dict(vehicle_id=np.full(t.size, vid), t_s=t, x_m=x0 + vx * (t - NOW), y_m=y0 + vy * (t - NOW),
                lane=np.broadcast_to(np.asarray(lane), t.shape).astype(np.int64))
    if heading is not None:
        cols["heading_rad"] = np.broadcast_to(np.asarray(heading, float), t.shape).copy()
    return cols


def cat(*tracks):
    return {k: np.concatenate([tr[k] for tr in tracks]) for k in tracks[0]}


def rows_of(r, vid):
    sel = r.vehicle_id == vid
    return r.t_s[sel], r.x_m[sel], r.y_m[sel], r.lane[sel], (None if r.heading_rad is None else r.heading_rad[sel])


@pytest.mark.parametrize("kw,match", [(dict(dt_s=0.0), "dt_s=0.0; expected a positive"),
                                      (dict(dt_s=float("nan")), "dt_s=nan"),
                                      (dict(num_steps=1), "num_steps=1; expected an integer >= 2"),
                                      (dict(num_steps=2.0), "num_steps=2.0"),
                                      (dict(max_gap_s=0.19), r"max_gap_s=0.19; expected at least dt_s = 0.2 s"),
                                      (dict(min_history_s=3.01), r"min_history_s=3.01; expected 0 .. 3 s"),
                                      (dict(min_history_s=-0.01), "min_history_s=-0.01")])
def test_rule_refuses_each_bad_value_naming_it(kw, match):
    with pytest.raises(InputError, match=match):
        ResampleRule(**kw)


def test_rule_accepts_its_bounds():
    ResampleRule(num_steps=2, max_gap_s=0.2, min_history_s=0.2)
    ResampleRule(num_steps=np.int64(16), min_history_s=3.0)
    ResampleRule(min_history_s=0.0)


def test_off_grid_rows_are_interpolated_exactly_on_a_straight_line():
    """10 Hz rows 30 ms off the grid, 2 m/s along y and 1 m/s along x: every grid sample lies
    on the line."""
    t = np.arange(6.53, 10.0, 0.1)
    r = resample_tracks(**line(4, t, vx=1.0, vy=2.0), t_now=NOW)
    assert r.status.tolist() == [FULL] and r.present_ids.tolist() == [4]
    gt, gx, gy, gl, _ = rows_of(r, 4)
    assert np.allclose(gt, GRID) and np.allclose(gx, GRID - NOW, atol=1e-9) and np.allclose(gy, 2 * (GRID - NOW), atol=1e-9)
    assert r.history_s.tolist() == [pytest.approx(3.0)] and r.t_now == NOW and gl.tolist() == [1] * 16


def test_rows_on_the_grid_pass_bit_for_bit_and_later_rows_are_ignored():
    t = np.r_[GRID, NOW + 0.1, NOW + 0.2]  # rows after t_now are not read
    tr = line(1, t, vy=3.0)
    tr["x_m"] = np.random.default_rng(0).normal(size=t.size)  # a jagged lateral path: no line to interpolate
    r = resample_tracks(**tr, t_now=NOW)
    gt, gx, gy, *_ = rows_of(r, 1)
    assert np.array_equal(gx, tr["x_m"][:16]) and np.array_equal(gy, tr["y_m"][:16])


def test_default_now_is_the_latest_row():
    r = resample_tracks(**cat(line(1, GRID[4:]), line(2, GRID[:-1] - 0.1)))  # the latest row: 10.0 s
    assert r.t_now == NOW and r.status.tolist() == [SHORT, FULL]


def test_a_vehicle_is_present_up_to_max_gap_after_its_last_row():
    on = line(1, np.arange(6.0, 9.51, 0.1))  # last row 0.5 s before now: present
    off = line(2, np.arange(6.0, 9.49, 0.1), x0=5.0)  # 0.51 s: gone
    r = resample_tracks(**cat(on, off, line(3, GRID, x0=-5.0)), t_now=NOW)
    assert r.present_ids.tolist() == [1, 3] and r.status.tolist() == [FULL, FULL]


def test_after_the_last_row_the_position_moves_on_at_the_last_two_rows_velocity():
    """Rows up to 9.7 s at 2 m/s, the last one moving at 5 m/s (a jump of 0.5 m in 0.1 s):
    the grid times 9.8 and 10.0 continue at 5 m/s from the last row."""
    t = np.arange(6.5, 9.71, 0.1)
    tr = line(1, t)
    tr["y_m"][-1] = tr["y_m"][-2] + 0.5
    r = resample_tracks(**tr, t_now=NOW)
    _, _, gy, *_ = rows_of(r, 1)
    last = tr["y_m"][-1]
    assert gy[-1] == pytest.approx(last + 5.0 * 0.3) and gy[-2] == pytest.approx(last + 5.0 * 0.1)
    assert gy[-3] == pytest.approx(2.0 * (9.6 - NOW))  # 9.6 is a row: inside the track


def test_a_long_gap_splits_the_track_and_only_the_part_after_it_counts():
    t = np.r_[np.arange(6.0, 8.01, 0.1), np.arange(8.6, 10.01, 0.1)]  # a 0.6 s gap at 8.0 -> 8.6
    r = resample_tracks(**line(1, t), t_now=NOW)
    assert r.status.tolist() == [SHORT] and r.history_s[0] == pytest.approx(1.4)
    t = np.r_[np.arange(6.0, 8.01, 0.1), np.arange(8.5, 10.01, 0.1)]  # a gap of exactly 0.5 s bridges
    r = resample_tracks(**line(1, t), t_now=NOW)
    assert r.status.tolist() == [FULL] and r.history_s[0] == pytest.approx(3.0)
    _, _, gy, *_ = rows_of(r, 1)
    assert np.allclose(gy, 2 * (GRID - NOW))  # interpolated across the bridged gap
    t = np.r_[np.arange(6.0, 7.01, 0.1), np.arange(7.6, 8.51, 0.1), np.arange(9.1, 10.01, 0.1)]  # two gaps
    r = resample_tracks(**line(1, t), t_now=NOW)
    assert r.status.tolist() == [SHORT] and r.history_s[0] == pytest.approx(0.8)  # after the last one


def test_status_by_the_history_covered_at_min_history():
    rule = ResampleRule(min_history_s=1.0)
    tracks = cat(line(1, np.arange(9.0, 10.01, 0.1)),  # 1.0 s: short (on the bound)
                 line(2, np.arange(9.1, 10.01, 0.1), x0=4.0),  # from 9.1 s: 4 grid steps, 0.8 s: too short
                 line(3, np.arange(6.95, 10.01, 0.1), x0=8.0),  # 3.05 s: full
                 line(4, [10.0], x0=12.0))  # one row now: too short (0 s)
    r = resample_tracks(**tracks, t_now=NOW, rule=rule)
    assert r.present_ids.tolist() == [1, 2, 3, 4]
    assert r.status.tolist() == [SHORT, TOO_SHORT, FULL, TOO_SHORT]
    assert r.history_s == pytest.approx([1.0, 0.8, 3.0, 0.0])  # counted in grid steps
    assert sorted(set(r.vehicle_id.tolist())) == [1, 3]  # too-short vehicles get no rows
    one = resample_tracks(**line(4, [10.0]), t_now=NOW, rule=ResampleRule(min_history_s=0.0))
    assert one.status.tolist() == [SHORT]  # min 0: a single row now is enough, and stands still
    assert np.allclose(rows_of(one, 4)[2], 0.0)


def test_a_short_history_is_filled_back_at_the_first_seconds_velocity():
    """Rows over the last 1.4 s: 4 m/s along y in the first covered second, 1 m/s after; the
    missing 8 earlier steps continue back from the first covered position at 4 m/s."""
    t = np.round(np.arange(8.6, 10.01, 0.2), 6)
    y = np.where(t <= 9.6 + 1e-9, 4.0 * (t - 9.6), 1.0 * (t - 9.6))
    tr = dict(vehicle_id=np.full(t.size, 2), t_s=t, x_m=np.zeros(t.size), y_m=y, lane=np.full(t.size, 3))
    r = resample_tracks(**tr, t_now=NOW)
    _, gx, gy, gl, _ = rows_of(r, 2)
    assert r.status.tolist() == [SHORT]
    assert np.allclose(gy[8:], y) and np.allclose(gy[:8], y[0] + 4.0 * (GRID[:8] - 8.6)) and np.allclose(gx, 0.0)
    assert gl.tolist() == [3] * 16


def test_fill_history_by_hand():
    xy = np.array([[[0.0, 0.0], [0.0, 1.0], [0.0, 2.0]]])  # 3 steps at 5 m/s
    out = fill_history(xy, 5, 0.2)
    assert out.shape == (1, 5, 2) and np.allclose(out[0, :, 1], [-2.0, -1.0, 0.0, 1.0, 2.0])
    assert np.allclose(fill_history(xy[:, :1], 3, 0.2)[0], 0.0)  # one step: standing
    assert np.array_equal(fill_history(xy, 3, 0.2), xy)  # nothing missing
    long = np.zeros((1, 8, 2))
    long[0, :, 1] = [0, 1, 2, 3, 4, 5, 7, 9]  # 5 m/s over the first second (5 steps), faster later
    assert np.allclose(fill_history(long, 10, 0.2)[0, :2, 1], [-2.0, -1.0])
    for m in (0, 6):
        with pytest.raises(InputError, match=f"history of {m} steps; expected 1 .. 5"):
            fill_history(np.zeros((1, m, 2)), 5, 0.2)


def test_lanes_from_the_nearer_row():
    """Rows 50 ms before each grid time (and 150 ms after the one before): each grid time
    takes the lane of the row just before it."""
    t = GRID - 0.05
    lanes = np.arange(16) % 3
    r = resample_tracks(**line(1, np.r_[t, NOW], lane=np.r_[lanes, 7]), t_now=NOW)
    assert rows_of(r, 1)[3].tolist() == lanes[:15].tolist() + [7]  # 7.0 takes 6.95's ... 10.0 is a row


def test_headings_interpolate_on_the_circle_and_nan_spreads_to_its_neighbours():
    """Rows 0.1 s off the grid with headings 3.1 and -3.1 rad in turn: every grid time between
    two of them points at pi (the plain average would say 0); a row without heading makes
    the grid times on either side of it NaN."""
    t = np.r_[GRID[0] - 0.1, GRID + 0.1]
    hd = np.where(np.arange(t.size) % 2, -3.1, 3.1)
    hd[5] = np.nan  # the row at GRID[4] + 0.1
    r = resample_tracks(**line(1, t, heading=hd), t_now=NOW)  # the rows after 10.0 s are not read
    gh = rows_of(r, 1)[4]
    assert np.isnan(gh[4]) and np.isnan(gh[5])  # the times just before and after the NaN row
    ok = np.delete(gh[:-1], [4, 5])  # 10.0 s is after the last row read (9.9 s): its heading
    assert np.all(np.abs(np.abs(ok) - np.pi) < 1e-3) and abs(gh[-1]) == pytest.approx(3.1)


def test_a_single_row_vehicle_keeps_its_heading():
    r = resample_tracks(**line(5, [10.0], heading=0.7), t_now=NOW, rule=ResampleRule(min_history_s=0.0))
    assert np.allclose(rows_of(r, 5)[4], 0.7)


def test_vehicles_come_back_in_id_order_whatever_the_row_order():
    tr = cat(line(9, GRID, x0=3.0), line(2, GRID), line(5, GRID, x0=-3.0))
    perm = np.random.default_rng(1).permutation(tr["t_s"].size)
    r = resample_tracks(**{k: v[perm] for k, v in tr.items()}, t_now=NOW)
    assert r.present_ids.tolist() == [2, 5, 9]
    assert r.vehicle_id.tolist() == [2] * 16 + [5] * 16 + [9] * 16
    assert np.allclose(rows_of(r, 9)[1], 3.0) and r.heading_rad is None
    assert r.vehicle_id.dtype == np.int64 and r.lane.dtype == np.int64


def test_no_lanes_given_means_no_lane_minus_one():
    tr = line(1, GRID)
    del tr["lane"]
    assert resample_tracks(**tr).lane.tolist() == [-1] * 16


def test_nobody_present_gives_empty_rows():
    r = resample_tracks(**line(1, GRID - 2.0), t_now=NOW)
    assert r.present_ids.size == 0 and r.vehicle_id.size == 0 and r.x_m.size == 0


def test_after_the_last_row_the_heading_needs_the_last_two_rows():
    """Grid times after the last row read the last two rows: NaN when the second-to-last has
    no heading; a missing heading three rows back does not matter there."""
    t = np.round(np.arange(6.9, 9.71, 0.2), 6)  # rows 0.1 s off the grid, the last at 9.7 s
    hd = np.full(t.size, 0.5)
    hd[-2] = np.nan
    gh = rows_of(resample_tracks(**line(1, t, heading=hd), t_now=NOW), 1)[4]
    assert np.isnan(gh[-1]) and np.isnan(gh[-2])  # 9.8 and 10.0 s
    hd = np.full(t.size, 0.5)
    hd[-3] = np.nan
    gh = rows_of(resample_tracks(**line(1, t, heading=hd), t_now=NOW), 1)[4]
    assert gh[-1] == pytest.approx(0.5) and gh[-2] == pytest.approx(0.5) and np.isnan(gh[-4])  # 9.4 s: by 9.3


def test_on_grid_headings_pass_as_given_even_outside_minus_pi_to_pi():
    r = resample_tracks(**line(1, GRID, heading=4.0), t_now=NOW)
    assert np.array_equal(rows_of(r, 1)[4], np.full(16, 4.0))


def test_fill_history_reads_the_first_second_or_what_there_is():
    xy = np.zeros((1, 3, 2))
    xy[0, :, 1] = [0.0, 2.0, 3.0]  # 10 m/s, then 5 m/s
    # dt 0.2: the first second would be 5 steps; with 3 it is the 2 there are: 3 m in 0.4 s
    assert np.allclose(fill_history(xy, 4, 0.2)[0, 0], [0.0, -1.5])
    # dt 1: one step is the first second: 2 m in 1 s
    assert np.allclose(fill_history(xy, 4, 1.0)[0, 0], [0.0, -2.0])


def test_a_clock_ending_at_zero_counts_the_history_the_same():
    t = GRID - NOW  # -3.0 .. 0.0
    r = resample_tracks(**line(1, t), t_now=0.0)
    assert r.status.tolist() == [FULL] and r.history_s[0] == pytest.approx(3.0)


def test_a_dropout_after_one_row_stands_and_after_two_moves_on():
    rule = ResampleRule(min_history_s=0.0)
    r = resample_tracks(**cat(line(1, [9.8], y0=3.0), line(2, [9.7, 9.8], vy=5.0, x0=4.0)), t_now=NOW, rule=rule)
    assert r.status.tolist() == [SHORT, SHORT]
    (_, x1, y1, *_), y2 = rows_of(r, 1), rows_of(r, 2)[2]
    assert y1[-1] == pytest.approx(y1[-2]) and x1[-1] == pytest.approx(x1[-2])  # one row: no velocity, it stands
    assert y2[-1] == pytest.approx(y2[-2] + 5.0 * 0.2)  # two rows: on at their 5 m/s


def test_a_grid_time_halfway_between_two_rows_takes_the_later_rows_lane():
    """Rows at 1.5 and 2.5 s, now 3.0: the grid time 2.0 is exactly halfway (binary-exact)."""
    tr = line(1, [0.5, 1.5, 2.5, 3.0], lane=[0, 1, 2, 3])
    r = resample_tracks(**tr, t_now=3.0, rule=ResampleRule(num_steps=6, max_gap_s=1.0, min_history_s=0.0))
    gt, _, _, gl, _ = rows_of(r, 1)
    assert gt[-6] == pytest.approx(2.0) and gl[-6] == 2


@pytest.mark.parametrize("cast", [np.float32, np.int32])
def test_any_numeric_input_resamples_as_its_float64_values(cast):
    t = np.arange(6.53, 10.0, 0.1)
    tr = line(4, t, vx=1.0, vy=2.0, heading=1.0)
    tr = {k: (v.astype(cast) if k in ("x_m", "y_m", "heading_rad") else v) for k, v in tr.items()}
    tr["vehicle_id"] = tr["vehicle_id"].astype(np.int32)
    tr["lane"] = tr["lane"].astype(np.int32)
    want = resample_tracks(**{k: v.astype(np.float64) if k in ("x_m", "y_m", "heading_rad") else v
                              for k, v in tr.items()}, t_now=NOW)
    got = resample_tracks(**tr, t_now=NOW)
    assert got.x_m.dtype == np.float64 and got.vehicle_id.dtype == np.int64 and got.lane.dtype == np.int64
    for k in ("x_m", "y_m", "heading_rad", "t_s"):
        assert np.array_equal(getattr(got, k), getattr(want, k))


def test_one_or_two_rows_off_the_grid_keep_or_interpolate_their_headings():
    """One row at 9.9 s heading 4.0 rad: the grid time 10.0 (and the filled steps) keep 4.0 as
    given; two rows at 9.7 and 9.9 s heading 0.5 and 1.5: the grid time 9.8 between them
    reads 1.0."""
    rule = ResampleRule(min_history_s=0.0)
    one = rows_of(resample_tracks(**line(1, [9.9], heading=4.0), t_now=NOW, rule=rule), 1)[4]
    assert one.dtype == np.float64 and np.array_equal(one, np.full(16, 4.0))
    two = rows_of(resample_tracks(**line(2, [9.7, 9.9], heading=[0.5, 1.5]), t_now=NOW, rule=rule), 2)[4]
    assert two[-2] == pytest.approx(1.0)


def _random_scene(rng):
    """10-25 vehicles of mixed rates, jitter, dropouts, long gaps, rows on the grid, late starts,
    NaN headings and lanes, rows in shuffled order."""
    cols = {k: [] for k in ("vehicle_id", "t_s", "x_m", "y_m", "lane", "heading_rad")}
    for vid in rng.choice(10 ** 6, int(rng.integers(10, 26)), replace=False):
        rate = rng.choice([0.04, 0.1, 0.2, 0.3])
        end = NOW - rng.uniform(0.0, 0.8)  # most are present at NOW, some not
        t = end - rate * np.arange(int(rng.uniform(0.0, 4.5) / rate) + 1)[::-1]
        t = np.unique(np.round(t / 0.2) * 0.2 if rng.random() < 0.2 else t + rng.normal(0, 0.01, t.size))
        t = t[rng.random(t.size) > 0.1] if t.size > 3 else t
        if t.size > 4 and rng.random() < 0.3:  # a long gap
            k = int(rng.integers(1, t.size - 1))
            t = np.r_[t[:k], t[k:] + rng.uniform(0.3, 2.0)]
        hd = rng.uniform(-np.pi, np.pi, t.size)
        hd[rng.random(t.size) < 0.1] = np.nan
        for k, v in (("vehicle_id", np.full(t.size, vid)), ("t_s", t), ("x_m", np.cumsum(rng.normal(1, 0.5, t.size))),
                     ("y_m", np.cumsum(rng.normal(0, 0.3, t.size))), ("lane", rng.integers(-1, 4, t.size)),
                     ("heading_rad", hd)):
            cols[k].append(v)
    cols = {k: np.concatenate(v) for k, v in cols.items()}
    perm = rng.permutation(cols["t_s"].size)
    return {k: v[perm] for k, v in cols.items()}


@pytest.mark.parametrize("seed", range(6))
def test_each_vehicle_resamples_as_it_would_alone(seed):
    """The rule is per vehicle: a scene's grid rows, statuses and history lengths are, vehicle by
    vehicle, those of its rows resampled alone at the same t_now (bit for bit: one scene's
    vehicles are computed together, so an index that strays into a neighbour's rows shows)."""
    rng = np.random.default_rng(seed)
    s = _random_scene(rng)
    now = NOW - (0.3 if seed % 2 else 0.0)
    rule = ResampleRule(max_gap_s=1.0, min_history_s=1.0) if seed % 3 == 2 else ResampleRule()
    r = resample_tracks(s["vehicle_id"], s["t_s"], s["x_m"], s["y_m"], s["lane"], s["heading_rad"], now, rule)
    assert {SHORT, TOO_SHORT} & set(r.status.tolist()) or seed > 3  # the scenes reach the rule's cases
    seen = 0
    for vid in np.unique(s["vehicle_id"]):
        m = s["vehicle_id"] == vid
        alone = resample_tracks(*(s[k][m] for k in ("vehicle_id", "t_s", "x_m", "y_m", "lane", "heading_rad")), now, rule)
        assert (vid in r.present_ids) == (vid in alone.present_ids)
        if vid not in r.present_ids:
            continue
        i = int(np.flatnonzero(r.present_ids == vid)[0])
        assert r.status[i] == alone.status[0] and r.history_s[i] == alone.history_s[0]
        rows = r.vehicle_id == vid
        for k in ("t_s", "x_m", "y_m", "lane", "heading_rad"):
            np.testing.assert_array_equal(getattr(r, k)[rows], getattr(alone, k), err_msg=f"vehicle {vid} {k}")
        seen += int(rows.any())
    assert seen >= 5
