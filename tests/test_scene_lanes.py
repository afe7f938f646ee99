"""c2ftp.evaluation.scene_lanes: each window's lane paths from the real MONA scene it was cut from."""
from __future__ import annotations

import numpy as np
import pytest

from tests.conftest import SHARED, need

SCENE = "C-DEU_MONAEast-2_1200_T-1279.xml"


@pytest.fixture(scope="module")
def scene_windows():
    from c2ftp.data.commonroad import read_commonroad
    from c2ftp.data.samples import build_recording
    f = need(SHARED / "data" / "mona" / "east") / SCENE
    t = read_commonroad(f)
    s = build_recording(str(t.recording[0]), t.vehicle_id, t.t_s, t.x_m, t.y_m, t.lane, heading_rad=t.heading_rad)
    return f, s.subset(np.arange(0, len(s), max(1, len(s) // 150)))


def test_windows_get_their_own_lanes_in_their_own_frame(scene_windows):
    from c2ftp.evaluation.scene_lanes import window_lane_paths
    from c2ftp_runtime.lane_paths import turn_rad
    f, s = scene_windows
    paths, counts = window_lane_paths(s, [f.parent])
    assert counts["windows"] == counts["in_scenes"] == len(s) and counts["frame_mismatch"] == 0
    assert counts["with_paths"] >= 0.9 * len(s)
    moving = np.hypot(*(s.hist[:, -1] - s.hist[:, -2]).T) > 0.5
    checked = 0
    for i in np.flatnonzero(moving):
        for p in paths[i] or []:
            # the target frame: the target at the origin heading +y, so its lane starts at its
            # projection (within half a lane) and runs ahead (the first metres' direction ~ +y)
            assert np.hypot(*p[0]) < 2.0
            far = p[np.hypot(*(p - p[0]).T) >= 3.0][0]
            assert (far - p[0])[1] > 0.8 * np.hypot(*(far - p[0]))
            checked += 1
    assert checked >= 50
    # the junction's lanes: some windows' paths curve as the runtime reads them
    assert any(max(turn_rad(p) for p in ps) >= 0.3 for ps in paths if ps)


def test_a_window_whose_frame_does_not_match_gets_none(scene_windows):
    from c2ftp.evaluation.scene_lanes import window_lane_paths
    f, s = scene_windows
    bad = s.subset(np.arange(4))
    bad.hist[1] += 0.5  # its history no longer the scene's in the frame rebuilt there
    paths, counts = window_lane_paths(bad, [f.parent])
    assert paths[1] is None and counts["frame_mismatch"] == 1 and paths[0] is not None


def test_windows_of_other_recordings_or_times_get_none(scene_windows):
    from c2ftp.evaluation.scene_lanes import window_lane_paths
    f, s = scene_windows
    other = s.subset(np.arange(3))
    other.recording[:] = "another scene"
    paths, counts = window_lane_paths(other, [f.parent])
    assert paths == [None] * 3 and counts["in_scenes"] == 0
    late = s.subset(np.arange(3))
    late.t_s[1] += 1e-3  # no row of that vehicle at that time
    paths, counts = window_lane_paths(late, [f.parent])
    assert paths[1] is None and counts["in_scenes"] == 2 and paths[0] is not None
