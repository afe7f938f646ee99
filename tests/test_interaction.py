"""c2ftp.data.interaction: INTERACTION-format vehicle track files written by hand (a car on a
circle of radius 20 m at 8 m/s with its tangent as psi_rad, a car straight on at 10 m/s), read by
the numbered rule and prepared into windows whose frames and motion classes are known."""
from __future__ import annotations

import json

import numpy as np
import pytest

from c2ftp.cli import main
from c2ftp.data.interaction import read_interaction
from c2ftp.data.samples import SampleSet
from c2ftp.data.tracks import DataFormatError
from c2ftp.metrics.motion import TURNING, STRAIGHT, motion_classes

R, V = 20.0, 8.0
HEADER = "track_id,frame_id,timestamp_ms,agent_type,x,y,vx,vy,psi_rad,length,width"


def scene(tmp_path, seconds=10.0):
    """DR_TEST/vehicle_tracks_000.csv: track 1 circles left about (0, 0) from (R, 0), track 2
    drives along +x at y = -40."""
    d = tmp_path / "DR_TEST"
    d.mkdir(exist_ok=True)
    rows = []
    for vid in (1, 2):
        for f in range(int(seconds * 10) + 1):
            t = f / 10
            if vid == 1:
                a = V * t / R
                x, y, psi = R * np.cos(a), R * np.sin(a), a + np.pi / 2
            else:
                x, y, psi = -50.0 + 10.0 * t, -40.0, 0.0
            rows.append(f"{vid},{f + 1},{int(round(t * 1000))},car,{x:.4f},{y:.4f},0,0,{psi:.6f},4.5,1.8")
    p = d / "vehicle_tracks_000.csv"
    p.write_text(HEADER + "\n" + "\n".join(rows) + "\n")
    return p


def test_the_rule_reads_time_heading_and_recording(tmp_path):
    t = read_interaction(scene(tmp_path))
    assert set(t.recording.tolist()) == {"DR_TEST/vehicle_tracks_000"}  # rule 2
    one = t.vehicle_id == 1
    assert t.t_s[one][:3] == pytest.approx([0.0, 0.1, 0.2])  # rule 3: ms -> s
    assert t.heading_rad[one][0] == pytest.approx(np.pi / 2) and t.heading_rad[~one][0] == 0.0
    assert np.all(t.lane == -1) and t.length_m[0] == 4.5 and t.width_m[0] == 1.8
    assert np.hypot(t.x_m[one], t.y_m[one]) == pytest.approx(np.full(one.sum(), R), abs=1e-3)


def test_prepared_windows_turn_on_the_circle_and_go_straight_on_the_line(tmp_path):
    scene(tmp_path)
    out = tmp_path / "prepared"
    assert main(["prepare", "--source", "interaction", str(tmp_path), "--split", "all", "--out", str(out), "--quiet"]) == 0
    s = SampleSet.load(out / "all.npz")
    summary = json.loads((out / "summary.json").read_text())
    assert summary["source"] == "interaction" and summary["splits"]["all"]["samples"] == len(s) > 0
    cls = motion_classes(s.hist, s.fut)
    circle = s.vehicle_id == 1
    assert circle.any() and (~circle).any()
    assert np.all(cls[circle] == TURNING) and np.all(cls[~circle] == STRAIGHT)
    # the target frame: the history ends at the origin heading +y; on the circle (turning left,
    # the centre to the left at (-R, 0)) every point is R from the centre
    h = s.hist[circle][0]
    assert np.allclose(h[-1], 0.0) and np.allclose(np.hypot(h[:, 0] + R, h[:, 1]), R, atol=0.05)
    assert np.allclose(s.fut[~circle][0][:, 0], 0.0, atol=1e-3)  # straight on along +y


def test_bad_files_are_refused_naming_the_file_and_what_was_expected(tmp_path):
    p = tmp_path / "vehicle_tracks_001.csv"
    p.write_text("track_id,frame_id,timestamp_ms,agent_type,x,y\n1,1,0,car,0,0\n")
    with pytest.raises(DataFormatError, match=r"vehicle_tracks_001.csv: missing column\(s\) \['psi_rad', 'length', 'width'\]"):
        read_interaction(p)
    p.write_text(HEADER + "\n1,1,100,car,0,0,0,0,0,4,2\n1,2,100,car,1,0,0,0,0,4,2\n")
    with pytest.raises(DataFormatError, match=r"vehicle_tracks_001.csv: line 3: vehicle 1 time 0.100 s does not increase"):
        read_interaction(p)
    p.write_text(HEADER + "\n1,1,0,car,0,0,0,0,0,nan,2\n")  # an unknown length is read
    assert np.isnan(read_interaction(p).length_m[0])
    p.write_text(HEADER + "\n1,1,0,car,0,nan,0,0,0,4,2\n")
    with pytest.raises(DataFormatError, match=r"line 2: a non-finite track_id, time, position or psi_rad"):
        read_interaction(p)
    with pytest.raises(DataFormatError, match=r"no files matching .*vehicle_tracks_.*--source interaction"):
        main_prepare_empty(tmp_path)


def main_prepare_empty(tmp_path):
    from c2ftp.data.prepare import expand_paths
    (tmp_path / "empty").mkdir()
    return expand_paths("interaction", [tmp_path / "empty"])
