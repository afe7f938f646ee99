"""The NGSIM and highD readers field by field, on files written here with values known by
construction (distinct lengths and widths, several recording periods, interleaved
locations, mirrored lanes), and each of their errors naming the file and the bad value."""
from __future__ import annotations

import numpy as np
import pytest

from c2ftp.data.highd import read_highd
from c2ftp.data.ngsim import read_ngsim
from c2ftp.data.tracks import ALONG_Y_RAD, DataFormatError

from .test_readers import ngsim_rows, write_raw

FT = 0.3048
CSV_HEADER = ("Vehicle_ID,Frame_ID,Total_Frames,Global_Time,Local_X,Local_Y,Global_X,Global_Y,v_Length,"
              "v_Width,v_Class,v_Vel,v_Acc,Lane_ID,Preceding,Following,Space_Headway,Time_Headway")


def write_csv(path, rows, locations=None):
    lines = [CSV_HEADER + (",Location" if locations is not None else "")]
    for i, r in enumerate(rows):
        lines.append(",".join(str(v) for v in r) + (f",{locations[i]}" if locations is not None else ""))
    path.write_text("\n".join(lines) + "\n")
    return path


def test_ngsim_raw_every_field_and_one_recording_per_period(tmp_path):
    """Two vehicles filmed in two periods (frame 0 at different epochs): two recordings named
    stem@epoch-ms; lengths and widths in feet become metres; integer ids, frames and lanes."""
    rows = ngsim_rows(7, range(100, 110), 6.0, 100.0, 30.0, 3, gt0=1118846978900)
    rows += ngsim_rows(8, range(100, 110), 18.0, 50.0, 20.0, 4, gt0=1118847978900)
    for r in rows[10:]:
        r[8], r[9] = 20.0, 7.0  # vehicle 8: 20 ft x 7 ft
    p = tmp_path / "trajectories-0750am.txt"
    write_raw(p, rows)
    t = read_ngsim(p)
    assert t.recording.tolist() == ["trajectories-0750am@1118846978900"] * 10 + ["trajectories-0750am@1118847978900"] * 10
    assert t.vehicle_id.dtype == np.int64 and t.lane.dtype == np.int64
    assert t.vehicle_id.tolist() == [7] * 10 + [8] * 10 and t.lane.tolist() == [3] * 10 + [4] * 10
    assert t.t_s[:10] == pytest.approx(0.1 * np.arange(100, 110))
    assert t.length_m == pytest.approx([15.0 * FT] * 10 + [20.0 * FT] * 10)
    assert t.width_m == pytest.approx([6.0 * FT] * 10 + [7.0 * FT] * 10)
    assert t.x_m[10] == pytest.approx(18.0 * FT) and t.y_m[10] == pytest.approx(50.0 * FT)
    assert t.heading_rad.tolist() == [ALONG_Y_RAD] * 20


def test_ngsim_raw_one_period_is_named_by_the_file(tmp_path):
    p = tmp_path / "trajectories-0805am.txt"
    write_raw(p, ngsim_rows(7, range(100, 105), 6.0, 100.0, 30.0, 3))
    assert read_ngsim(p).recording.tolist() == ["trajectories-0805am"] * 5


def test_ngsim_csv_without_location_is_named_by_the_file_and_period(tmp_path):
    p = write_csv(tmp_path / "us101.csv", ngsim_rows(5, range(10, 15), 12.0, 0.0, 20.0, 2))
    t = read_ngsim(p)
    assert t.recording.tolist() == ["us101@1118846978900"] * 5
    assert t.vehicle_id.dtype == np.int64 and t.lane.dtype == np.int64
    assert t.width_m == pytest.approx([6.0 * FT] * 5) and t.heading_rad.tolist() == [ALONG_Y_RAD] * 5


def test_ngsim_csv_interleaved_locations_come_out_sorted_by_recording_vehicle_and_time(tmp_path):
    a = ngsim_rows(1, range(10, 14), 12.0, 0.0, 20.0, 2)
    b = ngsim_rows(1, range(10, 14), 24.0, 0.0, 20.0, 5)
    c = ngsim_rows(1, range(10, 14), 6.0, 0.0, 20.0, 1)
    rows = [r for trio in zip(a, b, c) for r in trio]  # us-101, i-80, lankershim, us-101, ...
    t = read_ngsim(write_csv(tmp_path / "open.csv", rows, ["us-101", "i-80", "lankershim"] * 4))
    assert t.recording.tolist() == (["i-80@1118846978900"] * 4 + ["lankershim@1118846978900"] * 4
                                    + ["us-101@1118846978900"] * 4)
    assert t.lane.tolist() == [5] * 4 + [1] * 4 + [2] * 4
    assert t.t_s == pytest.approx([1.0, 1.1, 1.2, 1.3] * 3)


def test_ngsim_csv_interleaved_a_vehicle_out_of_order_is_refused_with_its_times(tmp_path):
    a = ngsim_rows(1, range(10, 14), 12.0, 0.0, 20.0, 2)
    a[1], a[2] = a[2], a[1]  # frames 10, 12, 11, 13: sorting would hide it
    b = ngsim_rows(1, range(10, 14), 24.0, 0.0, 20.0, 5)
    p = write_csv(tmp_path / "open.csv", [r for pair in zip(a, b) for r in pair], ["us-101", "i-80"] * 4)
    with pytest.raises(DataFormatError, match=r"open\.csv: .*vehicle 1 time 1\.100 s does not increase after 1\.200 s"):
        read_ngsim(p)


def test_ngsim_csv_a_repeated_frame_is_refused_naming_the_file(tmp_path):
    rows = ngsim_rows(5, range(10, 15), 12.0, 0.0, 20.0, 2)
    rows[3] = list(rows[2])
    p = write_csv(tmp_path / "dup.csv", rows)
    with pytest.raises(DataFormatError, match=r"dup\.csv: line 5: vehicle 5 time 1\.200 s does not increase"):
        read_ngsim(p)


@pytest.mark.parametrize("first,match", [
    ("a,b,c", r"line 1 has 1 fields; expected the 18 NGSIM columns"),  # a header without Vehicle_ID: raw rows
    ("Vehicle_ID", r"line 1 has 1 fields"),  # one column: not the CSV export
    ("Vehicle_ID,Frame_ID", r"missing column\(s\) \['Global_Time'"),  # the CSV export, incomplete
    (" ".join(["x"] * 18), r"line 1 is not numeric: expected raw NGSIM rows"),
])
def test_ngsim_format_is_told_by_the_first_line(tmp_path, first, match):
    p = tmp_path / "in.txt"
    p.write_text(first + "\n" + " ".join(["1"] * 18) + "\n")
    with pytest.raises(DataFormatError, match=r"in\.txt: " + match):
        read_ngsim(p)


def write_highd(d, frame_rate=25.0, directions=(2, 1, 1), extra_tracks=()):
    """Vehicle 1 drives toward +x (direction 2) in lane 5; vehicles 2 and 3 toward -x
    (direction 1) in lanes 2 and 3. Boxes 4.5 m long (highD width) and 1.8 m wide (height)."""
    (d / "01_recordingMeta.csv").write_text(f"id,frameRate,speedLimit\n1,{frame_rate},-1\n")
    meta = "id,width,height,initialFrame,finalFrame,numFrames,class,drivingDirection\n"
    meta += "".join(f"{i + 1},4.5,1.8,0,9,10,Car,{dr}\n" for i, dr in enumerate(directions))
    (d / "01_tracksMeta.csv").write_text(meta)
    lines = ["frame,id,x,y,width,height,xVelocity,yVelocity,laneId"]
    for vid, x0, dx, y, lane in ((1, 10.0, 1.0, 20.0, 5), (2, 400.0, -1.0, 8.0, 2), (3, 380.0, -1.0, 12.0, 3),
                                 *extra_tracks):
        lines += [f"{f},{vid},{x0 + dx * f:.2f},{y},4.5,1.8,25,0,{lane}" for f in range(10)]
    (d / "01_tracks.csv").write_text("\n".join(lines) + "\n")
    return d / "01_tracks.csv"


def test_highd_every_field_by_hand(tmp_path):
    t = read_highd(write_highd(tmp_path))
    v1, v2, v3 = (t.vehicle_id == v for v in (1, 2, 3))
    assert t.vehicle_id.dtype == np.int64 and t.lane.dtype == np.int64
    # centre = top-left + half the box; direction 2 as filmed, direction 1 turned half round
    assert t.y_m[v1][0] == pytest.approx(10.0 + 2.25) and t.x_m[v1][0] == pytest.approx(20.0 + 0.9)
    assert t.y_m[v2][0] == pytest.approx(-(400.0 + 2.25)) and t.x_m[v2][0] == pytest.approx(-(8.0 + 0.9))
    # direction 1's lanes 2, 3 mirrored to 3, 2 (lo + hi - lane); direction 2 keeps lane 5
    assert (t.lane[v1][0], t.lane[v2][0], t.lane[v3][0]) == (5, 3, 2)
    assert t.length_m == pytest.approx([4.5] * 30) and t.width_m == pytest.approx([1.8] * 30)
    assert t.heading_rad.tolist() == [ALONG_Y_RAD] * 30
    assert t.t_s[:10] == pytest.approx(np.arange(10) / 25.0)


def test_highd_a_frame_rate_of_one_hertz_is_read(tmp_path):
    assert read_highd(write_highd(tmp_path, frame_rate=1.0)).t_s[:3].tolist() == [0.0, 1.0, 2.0]


@pytest.mark.parametrize("rate", ["0", "-25"])
def test_highd_a_frame_rate_not_above_zero_is_refused(tmp_path, rate):
    with pytest.raises(DataFormatError, match=rf"01_recordingMeta\.csv: frameRate {float(rate)}; expected > 0"):
        read_highd(write_highd(tmp_path, frame_rate=rate))


def test_highd_file_names_and_companions(tmp_path):
    p = write_highd(tmp_path)
    other = tmp_path / "tracks01.csv"
    other.write_text(p.read_text())
    with pytest.raises(DataFormatError, match=r"tracks01\.csv: expected a highD file named XX_tracks\.csv"):
        read_highd(other)
    (tmp_path / "01_tracksMeta.csv").unlink()
    with pytest.raises(DataFormatError, match=r"01_tracks\.csv: companion file 01_tracksMeta\.csv not found beside it"):
        read_highd(p)


def test_highd_vehicles_without_a_meta_row_are_named_five_at_most(tmp_path):
    extra = [(v, 0.0, 1.0, 4.0, 2) for v in range(10, 16)]  # six vehicles the meta file lacks
    p = write_highd(tmp_path, extra_tracks=extra)
    with pytest.raises(DataFormatError, match=r"01_tracks\.csv: vehicle ids \[10, 11, 12, 13, 14\] have no row in "
                                              r"01_tracksMeta\.csv$"):
        read_highd(p)


def test_highd_a_driving_direction_other_than_1_or_2_names_the_first(tmp_path):
    with pytest.raises(DataFormatError, match=r"01_tracksMeta\.csv: drivingDirection 3; expected 1 or 2"):
        read_highd(write_highd(tmp_path, directions=(2, 3, 0)))


@pytest.mark.parametrize("name,header", [
    ("01_recordingMeta.csv", "id,speedLimit"), ("01_tracksMeta.csv", "id,width"), ("01_tracks.csv", "frame,id,x")])
def test_highd_a_missing_column_names_its_file(tmp_path, name, header):
    p = write_highd(tmp_path)
    (tmp_path / name).write_text(header + "\n" + ",".join(["1"] * len(header.split(","))) + "\n")
    with pytest.raises(DataFormatError, match=rf"{name.replace('.', '[.]')}: missing column"):
        read_highd(p)


def test_highd_frames_out_of_order_name_the_tracks_file(tmp_path):
    p = write_highd(tmp_path)
    lines = p.read_text().splitlines()
    lines[3], lines[4] = lines[4], lines[3]
    p.write_text("\n".join(lines) + "\n")
    with pytest.raises(DataFormatError, match=r"01_tracks\.csv: line 5: vehicle 1 time 0\.080 s does not increase after 0\.120 s"):
        read_highd(p)


def write_metric(path, rows):
    path.write_text("Vehicle_ID,Frame_ID,Global_Time,local_x(m),local_y(m)\n"
                    + "".join(f"{v},{f},{1118846978900 + 100 * f},{x},{y}\n" for v, f, x, y in rows))
    return path


def test_ngsim_metric_every_field_and_lanes_of_3_66_m(tmp_path):
    from c2ftp.data.ngsim_metric import read_ngsim_metric
    rows = [(42, 100 + i, x, 10.0 + i) for i, x in enumerate((0.5, 3.65, 3.67, 7.4, 18.4))]
    t = read_ngsim_metric(write_metric(tmp_path / "42.csv", rows))
    assert t.vehicle_id.dtype == np.int64 and t.lane.dtype == np.int64 and t.vehicle_id.tolist() == [42] * 5
    assert t.lane.tolist() == [1, 1, 2, 3, 6]  # floor(x / 3.66) + 1
    assert t.t_s == pytest.approx(0.1 * np.arange(100, 105))
    assert t.recording.tolist() == ["us101@1118846978900"] * 5
    assert t.heading_rad.tolist() == [ALONG_Y_RAD] * 5


def test_ngsim_metric_errors_name_the_file(tmp_path):
    from c2ftp.data.ngsim_metric import read_ngsim_metric
    p = tmp_path / "7.csv"
    p.write_text("Vehicle_ID,Frame_ID,local_x(m)\n7,1,0.5\n")
    with pytest.raises(DataFormatError, match=r"7\.csv: missing column\(s\) \['Global_Time', 'local_y\(m\)'\]"):
        read_ngsim_metric(p)
    write_metric(p, [(7, 5, 1.0, 0.0), (7, 4, 1.0, 1.0)])
    with pytest.raises(DataFormatError, match=r"7\.csv: line 3: vehicle 7 time 0\.400 s does not increase"):
        read_ngsim_metric(p)
