"""Readers on files the tests write (NGSIM raw/CSV, highD) and on the real shared data."""
from __future__ import annotations

import json

import numpy as np
import pytest

from c2ftp.cli import main
from c2ftp.data.highd import read_highd
from c2ftp.data.ngsim import read_ngsim
from c2ftp.data.tracks import DataFormatError

from .conftest import COMMONROAD_DIR, METRIC_DIR, need


def ngsim_rows(vid, frames, x_ft, y0_ft, v_fts, lane, gt0=1118846978900):
    rows = []
    for i, f in enumerate(frames):
        y = y0_ft + v_fts * 0.1 * i
        rows.append([vid, f, len(frames), gt0 + 100 * f, x_ft, y, 0, 0, 15.0, 6.0, 2, v_fts, 0, lane, 0, 0, 0, 0])
    return rows


def write_raw(path, rows):
    path.write_text("\n".join("  ".join(f"{v:.3f}" if isinstance(v, float) else str(v) for v in r) for r in rows) + "\n")


def test_ngsim_raw_feet_to_metres(tmp_path):
    rows = ngsim_rows(7, range(100, 200), 6.0, 100.0, 30.0, 1)
    p = tmp_path / "trajectories-0750am-0805am.txt"
    write_raw(p, rows)
    t = read_ngsim(p)
    assert np.allclose(t.x_m, 6.0 * 0.3048)
    assert np.isclose(t.y_m[0], 100.0 * 0.3048) and np.isclose(t.y_m[10] - t.y_m[0], 30.0 * 0.3048)
    assert np.isclose(t.length_m[0], 15.0 * 0.3048) and t.lane[0] == 1
    assert np.isclose(t.t_s[1] - t.t_s[0], 0.1)


def test_ngsim_csv_several_locations(tmp_path):
    hdr = ("Vehicle_ID,Frame_ID,Total_Frames,Global_Time,Local_X,Local_Y,Global_X,Global_Y,v_length,"
           "v_Width,v_Class,v_Vel,v_Acc,Lane_ID,Preceding,Following,Space_Headway,Time_Headway,Location")
    lines = [hdr]
    for loc, vid in (("us-101", 1), ("i-80", 1)):
        for r in ngsim_rows(vid, range(10, 20), 12.0, 0.0, 20.0, 2):
            lines.append(",".join(str(v) for v in r) + f",{loc}")
    p = tmp_path / "open.csv"
    p.write_text("\n".join(lines) + "\n")
    t = read_ngsim(p)
    assert len(t) == 20 and len(set(t.recording)) == 2


@pytest.mark.parametrize("case,match", [
    ("malformed", "line|row"), ("missing_col", "missing column"), ("nonmono", "does not increase"),
    ("empty", "empty"), ("wrong_format", "fields|column|expected")])
def test_bad_input_names_the_file_and_writes_nothing(tmp_path, case, match, capsys):
    rows = ngsim_rows(1, range(1, 100), 6.0, 0.0, 30.0, 2)
    p = tmp_path / "in.txt"
    if case == "malformed":
        write_raw(p, rows)
        lines = p.read_text().splitlines()
        lines[5] = lines[5].replace(lines[5].split()[4], "abc")
        p.write_text("\n".join(lines) + "\n")
    elif case == "missing_col":
        p = tmp_path / "in.csv"
        p.write_text("Vehicle_ID,Frame_ID,Local_X\n1,2,3\n")
    elif case == "nonmono":
        rows[10], rows[11] = rows[11], rows[10]
        write_raw(p, rows)
    elif case == "empty":
        p.write_text("")
    elif case == "wrong_format":
        p.write_text("<?xml version='1.0'?><commonRoad/>\n")
    out = tmp_path / "out"
    with pytest.raises(DataFormatError, match=match):
        read_ngsim(p)
    rc = main(["prepare", "--source", "ngsim", str(p), "--out", str(out), "--quiet"])
    assert rc != 0
    err = capsys.readouterr().err
    assert str(p) in err
    assert not out.exists() and not list(tmp_path.glob(".out*"))


def test_unreadable_path_is_a_clear_error(tmp_path, capsys):
    rc = main(["prepare", "--source", "ngsim-metric", str(tmp_path / "nope.csv"), "--out", str(tmp_path / "o")])
    assert rc != 0 and "no such file" in capsys.readouterr().err


def write_highd(d, frame_rate=25):
    """Two vehicles: id 1 drives right (dir 2) in lane 5, id 2 drives left (dir 1) lane 2."""
    (d / "01_recordingMeta.csv").write_text(f"id,frameRate,speedLimit\n1,{frame_rate},-1\n")
    (d / "01_tracksMeta.csv").write_text("id,width,height,initialFrame,finalFrame,numFrames,class,drivingDirection\n"
                                         "1,4.0,2.0,0,249,250,Car,2\n2,4.0,2.0,0,249,250,Car,1\n"
                                         "3,4.0,2.0,0,249,250,Car,1\n")
    lines = ["frame,id,x,y,width,height,xVelocity,yVelocity,laneId"]
    for f in range(250):
        lines.append(f"{f},1,{10 + 1.0 * f:.2f},20.0,4.0,2.0,25,0,5")
    for f in range(250):
        lines.append(f"{f},2,{400 - 1.0 * f:.2f},8.0,4.0,2.0,-25,0,2")
    for f in range(250):
        lines.append(f"{f},3,{380 - 1.0 * f:.2f},12.0,4.0,2.0,-25,0,3")
    (d / "01_tracks.csv").write_text("\n".join(lines) + "\n")
    return d / "01_tracks.csv"


def test_highd_directions_flipped_along_travel(tmp_path):
    t = read_highd(write_highd(tmp_path))
    assert set(t.recording) == {"highd-01-dir1", "highd-01-dir2"}
    for v in (1, 2, 3):
        y = t.y_m[t.vehicle_id == v]
        assert np.all(np.diff(y) > 0), "y grows along travel in both directions"
        assert np.allclose(np.diff(t.t_s[t.vehicle_id == v]), 1 / 25)
    # upper direction: lane 3 lies below lane 2 in the image = to the driver's left
    l2, l3 = t.lane[t.vehicle_id == 2][0], t.lane[t.vehicle_id == 3][0]
    x2, x3 = t.x_m[t.vehicle_id == 2][0], t.x_m[t.vehicle_id == 3][0]
    assert l3 < l2 and x3 < x2, "lanes ascend to the right of travel"
    assert np.isclose(t.x_m[t.vehicle_id == 1][0], 21.0)  # centre = top-left + height / 2


def test_highd_prepare_end_to_end(tmp_path):
    p = write_highd(tmp_path)
    rc = main(["prepare", "--source", "highd", str(p), "--out", str(tmp_path / "o"), "--split", "all", "--quiet"])
    assert rc == 0
    with np.load(tmp_path / "o" / "all.npz") as z:
        # 10 s at 25 Hz -> 5 Hz steps 0..49; full 3 s + 5 s windows: t = 3.0 .. 4.8 (10 per vehicle)
        assert z["hist"].shape == (30, 16, 2)
        i = np.flatnonzero((z["vehicle_id"] == 2) & np.isclose(z["t_s"], 3.0))[0]
        # vehicle 3 (lane 3 = left of 2 after mirroring) is 20 m ahead of 2 along travel
        cell = 0 * 13 + int(np.floor((20.0 + 27.432) / 4.572 + 0.5))
        assert z["nbrs_mask"][i].nonzero()[0].tolist() == [cell]


def test_real_metric_set(tmp_path):
    need(METRIC_DIR)
    rc = main(["prepare", "--source", "ngsim-metric", str(METRIC_DIR), "--out", str(tmp_path / "m"), "--quiet"])
    assert rc == 0
    summ = json.loads((tmp_path / "m" / "summary.json").read_text())
    assert len(summ["files"]) == 370 and summ["track_rows"] == 214267
    n = {k: v["samples"] for k, v in summ["splits"].items()}
    assert 60_000 < sum(n.values()) < 120_000 and n["train"] > n["test"] > n["val"]
    with np.load(tmp_path / "m" / "test.npz") as z:
        for k in ("hist", "fut", "nbrs"):
            assert np.all(np.isfinite(z[k]))
        last = z["nbrs"][..., -1, 1][z["nbrs_mask"]]
        assert np.all(np.abs(last) < 27.432)
        assert 0.2 < z["nbrs_mask"].sum(1).mean() < 5
        assert set(np.unique(z["lat"])) <= {0, 1, 2}


def test_real_commonroad_lane_headings_follow_the_traffic(tmp_path):
    """Scene-frame positions; each row's lane heading points the way the vehicle moves."""
    from c2ftp.data.commonroad import read_commonroad
    files = sorted(need(COMMONROAD_DIR).glob("*.xml"))
    for f in files[:4]:
        t = read_commonroad(f)
        same = (t.vehicle_id[1:] == t.vehicle_id[:-1])
        dx, dy = np.diff(t.x_m)[same], np.diff(t.y_m)[same]
        step = np.hypot(dx, dy)
        moving = step > 0.5  # > 2.5 m/s at 5 Hz
        h = t.heading_rad[:-1][same][moving]
        cos = (dx[moving] * np.cos(h) + dy[moving] * np.sin(h)) / step[moving]
        assert moving.sum() > 500 and np.median(cos) > 0.99 and np.mean(cos > 0.9) > 0.98
        assert 1 <= t.lane.min() and t.lane.max() <= 8
    rc = main(["prepare", "--source", "commonroad", *map(str, files), "--out", str(tmp_path / "c"), "--quiet"])
    assert rc == 0
    summ = json.loads((tmp_path / "c" / "summary.json").read_text())
    assert summ["split"] == "by-recording" and summ["splits"]["train"]["mean_neighbours"] > 1


@pytest.mark.parametrize("source,path,pattern", [("ngsim-metric", METRIC_DIR, "*.csv"),
                                                 ("commonroad", COMMONROAD_DIR, "*.xml")])
def test_every_real_sample_passes_the_runtime_plausibility_checks(source, path, pattern):
    """The unit / frame checks must never refuse real data (all shared files, batches of 1
    and 64); the same samples in feet are refused for most batches."""
    from c2ftp.data.prepare import read_tracks
    from c2ftp.data.samples import build_samples
    from c2ftp_runtime import DEFAULT_SPEC, InputError
    from c2ftp_runtime.plausibility import check_inputs
    s = build_samples(read_tracks(source, sorted(need(path).glob(pattern)), show_progress=False))
    assert len(s) > 1000
    for bs in (1, 64):
        for a in range(0, len(s), bs):
            check_inputs(s.hist[a:a + bs], s.nbrs[a:a + bs], s.nbrs_mask[a:a + bs], DEFAULT_SPEC)
    refused = 0
    batches = range(0, len(s), 256)
    for a in batches:
        try:
            ft = np.float32(1 / 0.3048)
            check_inputs(s.hist[a:a + 256] * ft, s.nbrs[a:a + 256] * ft, s.nbrs_mask[a:a + 256], DEFAULT_SPEC)
        except InputError as e:
            assert "feet" in str(e)
            refused += 1
    assert refused >= 0.7 * len(batches)
