"""The plausibility bounds (c2ftp_runtime/plausibility.py) at their edges: each documented
bound (20 m per step, 90 m/s over the last second, the grid's reach, 40 m aside, a median of
8 m over at least 8 adjacent-lane neighbours, lanes at most 7 m wide in the lower quartile)
holds on the value itself and refuses just above it, with inputs built so that the quantity
checked is known exactly. Torch-free."""
from __future__ import annotations

import numpy as np
import pytest

from c2ftp_runtime import InputError
from c2ftp_runtime.featurize import FeatureSpec
from c2ftp_runtime.plausibility import check_inputs, check_tracks

# cell 4 m: the neighbour reach (half range + a cell) is 6 x 4 + 4 = 28 m, exactly
SPEC = FeatureSpec(cell_m=4.0)
LEFT, OWN, RIGHT = range(0, 13), range(13, 26), range(26, 39)  # cells by column (13 rows each)


def still(b=1, spec=SPEC):
    """b targets standing at the origin: hist [b, T, 2], no neighbours."""
    t = spec.num_hist_steps
    return np.zeros((b, t, 2)), np.zeros((b, spec.num_cells, t, 2)), np.zeros((b, spec.num_cells), bool)


def along_y(steps_m):
    """A history ending at (0, 0) whose steps along +y are ``steps_m`` (oldest first): [T, 2]."""
    y = -np.cumsum(np.asarray(steps_m, float)[::-1])[::-1]
    return np.stack([np.zeros(len(steps_m) + 1), np.append(y, 0.0)], -1)


def refuses(hist, nbrs, mask, match, spec=SPEC):
    with pytest.raises(InputError, match=match):
        check_inputs(hist, nbrs, mask, spec)


# --- the target's own history -----------------------------------------------------------

def test_origin_tolerance_is_one_millimetre_and_the_message_gives_the_last_step():
    h, nb, m = still(2)
    h[0, -1] = (0.001, 0.0)  # on the bound: passes (and is not the target named below)
    check_inputs(h, nb, m, SPEC)
    h[1, -1] = (0.25, -0.5)
    h[1, -2] = (7.0, 7.0)  # the step before differs: the message must name the last one
    refuses(h, nb, m, r"hist of target 1: last step at \(0\.250, -0\.500\) m")


def test_a_step_of_20_m_passes_and_20_01_m_is_refused_naming_the_step():
    h, nb, m = still(2)
    h[0] = along_y([20.0] + [0.0] * 14)  # the long step first, then standing: slow over the last second
    check_inputs(h, nb, m, SPEC)
    h[1] = along_y([0.0, 0.0, 20.01] + [0.0] * 12)
    refuses(h, nb, m, r"hist of target 1: step 2 -> 3 is 20\.0 m")


def test_speed_over_the_last_second_90_mps_passes_91_refused_naming_the_target():
    h, nb, m = still(3)
    h[0] = along_y([0.0] * 10 + [18.0] * 5)  # 90 m/s over the last second exactly ...
    h[0, :, 0] = 0.001  # ... 1 mm aside all along (the displacement, not the positions, counts)
    check_inputs(h, nb, m, SPEC)
    h[2] = along_y([0.0] * 10 + [18.2] * 5)  # 91 m/s, the second before it standing
    refuses(h, nb, m, r"hist of target 2: 91\.0 m/s over the last second")


def test_speed_is_read_over_the_last_second_only():
    """The window is 1 s (5 steps at 0.2 s), ending now: a burst in the last step under an
    88 m/s second passes, and so do fast steps before the last second (which a 2 s window or
    one that does not end now would count)."""
    h, nb, m = still(1)
    h[0] = along_y([0.0] * 10 + [16.5] * 4 + [19.0])  # last step 95 m/s, the second 85 m/s
    check_inputs(h, nb, m, SPEC)
    h[0] = along_y([19.0] * 6 + [5.0] * 4 + [17.6] * 5)  # 88 m/s; fast before, slow just before
    check_inputs(h, nb, m, SPEC)


def test_speed_window_at_another_sample_rate():
    """At dt = 0.15 s the window is round(1 / 0.15) = 7 steps = 1.05 s: 88 m/s (13.2 m per
    step) passes, 91 m/s is refused and reported as 91.0 m/s."""
    spec = FeatureSpec(cell_m=4.0, dt_s=0.15)
    h, nb, m = still(1, spec)
    h[0] = along_y([0.0] * 8 + [88.0 * 0.15] * 7)
    check_inputs(h, nb, m, spec)
    h[0] = along_y([0.0] * 8 + [91.0 * 0.15] * 7)
    refuses(h, nb, m, r"91\.0 m/s over the last second", spec)


# --- neighbours -------------------------------------------------------------------------

def test_neighbour_step_of_20_m_passes_above_refused_naming_target_and_cell():
    h, nb, m = still(2)
    m[1, 5] = True
    nb[1, 5, :, 1] = np.append(np.full(8, -20.0), np.zeros(8))  # one 20 m step, then standing
    check_inputs(h, nb, m, SPEC)
    nb[1, 5, :8, 1] = -20.5
    refuses(h, nb, m, r"nbrs of target 1, cell 5: a step of 20\.5 m")


def test_neighbour_steps_are_judged_per_step_and_only_where_the_mask_is_set():
    """A neighbour at 30 m/s (6 m per step) for the whole history passes (the norm is per
    step, not over time); garbage in an unoccupied cell is not read."""
    h, nb, m = still(1)
    m[0, 20] = True
    nb[0, 20, :, 1] = 6.0 * np.arange(-15, 1)
    nb[0, 3, :, 0] = 1e4 * np.arange(16)  # cell 3 unoccupied
    check_inputs(h, nb, m, SPEC)


def test_neighbour_reach_lateral_bound_is_the_grid_range_plus_a_cell():
    h, nb, m = still(1)
    m[0, 20] = True
    nb[0, 20, :, 1] = np.linspace(20.0, 28.0, 16)  # now exactly at the 28 m reach
    check_inputs(h, nb, m, SPEC)
    nb[0, 20, :, 1] = np.linspace(21.0, 29.0, 16)  # now at 29 m; a step before it at 28.5 m
    refuses(h, nb, m, r"cell 20: the neighbour is now at \(0\.0, 29\.0\) m")


def test_neighbour_reach_longitudinal_bound_is_40_m_aside():
    h, nb, m = still(1)
    m[0, 2] = True
    nb[0, 2, :, 0] = 40.0  # exactly 40 m aside, level with the target
    check_inputs(h, nb, m, SPEC)
    nb[0, 2, :, 0] = 41.0
    refuses(h, nb, m, r"cell 2: the neighbour is now at \(41\.0, 0\.0\) m")


def place(nb, m, cells, dx_m):
    for c in cells:
        m[0, c] = True
        nb[0, c, :, 0] = dx_m


def test_adjacent_median_refuses_from_eight_neighbours_above_8_m():
    h, nb, m = still(1)
    place(nb, m, LEFT[:7], 9.0)  # 7 adjacent neighbours 9 m aside: too few to judge
    check_inputs(h, nb, m, SPEC)
    place(nb, m, RIGHT[:1], 9.0)  # the 8th
    refuses(h, nb, m, r"the 8 neighbours in the adjacent lanes are a median 9\.0 m aside")


def test_adjacent_median_of_exactly_8_m_passes():
    h, nb, m = still(1)
    place(nb, m, LEFT[:4], 7.0)
    place(nb, m, RIGHT[:4], 9.0)  # median (7 + 9) / 2 = 8
    check_inputs(h, nb, m, SPEC)


def test_adjacent_median_reads_the_adjacent_lanes_only():
    """Own-lane neighbours (column 0, dx 0) do not dilute the median of the adjacent ones,
    unoccupied cells do not count, and the right lane counts like the left."""
    h, nb, m = still(1)
    place(nb, m, RIGHT[:8], 9.0)
    place(nb, m, OWN[:12], 0.0)
    refuses(h, nb, m, r"the 8 neighbours in the adjacent lanes")


def test_adjacent_lanes_on_a_five_column_grid():
    """With 5 columns the own lane is the middle one (cells 26-38): own-lane neighbours still
    do not count."""
    spec = FeatureSpec(cell_m=4.0, grid_cols=5)
    h, nb, m = still(1, spec)
    place(nb, m, range(0, 8), 9.0)
    place(nb, m, range(26, 38), 0.0)
    refuses(h, nb, m, r"the 8 neighbours in the adjacent lanes", spec)


# --- raw tracks ---------------------------------------------------------------------------

def rows(*vehicles):
    """(vehicle id, [(t, x, y), ...]) ... -> the four 1-D arrays, rows shuffled (any order)."""
    v, t, x, y = [], [], [], []
    for vid, pts in vehicles:
        for ti, xi, yi in pts:
            v.append(vid), t.append(ti), x.append(xi), y.append(yi)
    order = np.random.default_rng(0).permutation(len(v))
    return (np.array(v, np.int64)[order], np.array(t, float)[order], np.array(x, float)[order],
            np.array(y, float)[order])


def test_raw_track_speed_90_passes_95_refused_naming_vehicle_and_times():
    ok = [(0.0, 0.0, 0.0), (0.5, 0.0, 45.0), (1.0, 0.0, 90.0)]  # 90 m/s
    check_tracks(*rows((3, ok)))
    fast = [(2.0, 0.0, 0.0), (2.1, 0.0, 5.0), (2.2, 0.0, 14.5), (2.3, 0.0, 19.0)]  # 95 m/s from 2.1 s
    # the fast vehicle is neither the first id nor the earliest rows
    # vehicle 3 at exactly 90 m/s sorts first: the message names the one above the bound
    with pytest.raises(InputError, match=r"vehicle 7: 95\.0 m/s between t = 2\.10 s and 2\.20 s"):
        check_tracks(*rows((3, [(5.0, 0.0, 0.0), (5.5, 0.0, 45.0)]), (7, fast)))


def test_raw_track_speed_is_checked_before_the_first_vehicles_first_row():
    fast = [(0.0, 0.0, 0.0), (0.1, 0.0, 9.5)]  # 95 m/s, earlier than every row of vehicle 1
    with pytest.raises(InputError, match=r"vehicle 2: 95\.0 m/s"):
        check_tracks(*rows((1, [(5.0, 0.0, 0.0), (5.1, 0.0, 1.0)]), (2, fast)))


def test_raw_track_speed_never_pairs_rows_of_two_vehicles():
    """Two slow vehicles 500 m apart, one after the other in time: no speed between them."""
    check_tracks(*rows((1, [(0.0, 0.0, 0.0), (0.4, 0.0, 4.0)]), (2, [(0.5, 500.0, 0.0), (0.9, 500.0, 4.0)])))


def lane_rows(target_lane, others, t_now=10.0, origin=(0.0, 0.0), forward=(0.0, 1.0), target_row=True):
    """A target at ``origin`` heading ``forward`` in ``target_lane`` (with its own row now,
    unless not ``target_row``) and rows now at (lateral, along travel) offsets in its frame with
    lane ids: others [(lat_m, along_m, lane)] -> check_tracks' keyword arguments."""
    o, f = np.asarray(origin, float), np.asarray(forward, float)
    f = f / np.linalg.norm(f)
    right = np.array([f[1], -f[0]])  # x' (lateral, +: right of travel)
    pts = [o] * target_row + [o + lat * right + along * f for lat, along, _ in others]
    lanes = [target_lane] * target_row + [la for *_, la in others]
    xy = np.array(pts)
    n = len(pts)
    return dict(vehicle_id=np.arange(n, dtype=np.int64) + (not target_row), t_s=np.full(n, t_now), x_m=xy[:, 0],
                y_m=xy[:, 1], lane=np.array(lanes, np.int64), origin_xy=o[None], forward_xy=f[None],
                target_lane=np.array([target_lane], np.int64))


def test_lane_width_of_7_m_passes_and_above_is_refused():
    check_tracks(**lane_rows(2, [(7.0, 0.0, 3), (-7.0, 5.0, 1)]))
    with pytest.raises(InputError, match=r"imply lanes 7\.5 m wide"):
        check_tracks(**lane_rows(2, [(7.5, 0.0, 3), (-7.5, 5.0, 1)]))


def test_lane_width_is_the_lower_quartile_of_offset_per_lane():
    """Widths 3, 7.5, 7.5, 7.5, 7.5: the quartile reads 7.5 (refused), not the minimum; widths
    3, 7, 100, 100, 100: it reads 7.0 (passes), not a hair above the quartile. Rows two lanes
    aside count their offset per lane (7.4 m over 2 lanes = 3.7 m)."""
    with pytest.raises(InputError, match=r"lanes 7\.5 m wide"):
        check_tracks(**lane_rows(5, [(3.0, 0.0, 6)] + [(7.5 * s, 2.0 * k, 5 + s) for k, s in
                                                       enumerate((1, -1, 1, -1))]))
    check_tracks(**lane_rows(5, [(3.0, 0.0, 6), (-7.0, 1.0, 4), (100.0, 2.0, 6), (-100.0, 3.0, 4),
                                 (100.0, 4.0, 6)]))
    check_tracks(**lane_rows(5, [(7.4, 0.0, 7), (-7.4, 3.0, 3)]))


def test_lane_width_counts_rows_two_lanes_aside_and_60_m_along_travel():
    with pytest.raises(InputError, match=r"lanes 12\.0 m wide"):  # feet: 12 per lane
        check_tracks(**lane_rows(3, [(24.0, 0.0, 5), (-24.0, 2.0, 1)]))
    with pytest.raises(InputError, match=r"lanes 12\.0 m wide"):
        check_tracks(**lane_rows(3, [(12.0, 60.0, 4), (-12.0, -60.0, 2)]))


def test_lane_width_ignores_rows_beyond_60_m_or_3_lanes_in_a_turned_frame():
    """Target at (500, 300) heading north-east: rows 100 m ahead, or three lanes aside, are
    another road's (left out) even with implausible widths."""
    kw = dict(origin=(500.0, 300.0), forward=(1.0, 1.0))
    check_tracks(**lane_rows(3, [(12.0, 100.0, 4), (-12.0, 110.0, 2), (36.0, 0.0, 6), (-36.0, 5.0, 0)], **kw))
    with pytest.raises(InputError, match=r"lanes 12\.0 m wide"):  # 50 m ahead: inside
        check_tracks(**lane_rows(3, [(12.0, 50.0, 4), (-12.0, 50.0, 2)], **kw))


def test_lane_width_needs_two_rows_now_and_two_used():
    check_tracks(**lane_rows(3, [(12.0, 0.0, 4)]))  # one row to judge by: no verdict
    with pytest.raises(InputError, match=r"lanes 12\.0 m wide"):  # two rows now, neither the target's
        check_tracks(**lane_rows(2, [(12.0, 0.0, 3), (-12.0, 4.0, 1)], target_row=False))
    with pytest.raises(InputError, match=r"lanes 12\.0 m wide"):  # target lane 0, neighbours from lane 0
        check_tracks(**lane_rows(0, [(12.0, 0.0, 1), (24.0, 3.0, 2)]))
    with pytest.raises(InputError, match=r"lanes 12\.0 m wide"):
        check_tracks(**lane_rows(1, [(-12.0, 0.0, 0), (12.0, 3.0, 2)]))


def test_lane_width_reads_the_rows_now_only():
    """Rows half a second old (before a lane change) do not count: now the offsets say feet."""
    kw = lane_rows(2, [(12.0, 0.0, 3), (-12.0, 4.0, 1)])
    old = dict(vehicle_id=np.array([1, 2]), t_s=np.full(2, 9.5), x_m=np.array([3.0, -3.0]),
               y_m=np.array([-5.0, -1.0]), lane=np.array([3, 1]))
    for k, v in old.items():
        kw[k] = np.concatenate([kw[k], v])
    with pytest.raises(InputError, match=r"lanes 12\.0 m wide"):
        check_tracks(**kw)


@pytest.mark.parametrize("drop", ["lane", "origin_xy", "target_lane"])
def test_lane_width_needs_lanes_frames_and_target_lanes(drop):
    kw = lane_rows(2, [(12.0, 0.0, 3), (-12.0, 4.0, 1)])
    kw[drop] = None
    check_tracks(**kw)  # nothing to judge the width by: no verdict, no crash


def test_lane_width_with_no_targets_is_no_verdict():
    kw = lane_rows(2, [(12.0, 0.0, 3), (-12.0, 4.0, 1)])
    kw["origin_xy"], kw["forward_xy"], kw["target_lane"] = np.zeros((0, 2)), np.zeros((0, 2)), np.zeros(0, np.int64)
    check_tracks(**kw)
