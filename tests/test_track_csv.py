"""The project's plain track CSV (c2ftp/data/track_csv.py): what is written reads back (to
the written precision), with or without headings; a time going back within a vehicle is
refused naming the file's line; a reader error becomes the readers' DataFormatError."""
from __future__ import annotations

import numpy as np
import pytest

from c2ftp.data.track_csv import read_track_csv, write_track_csv
from c2ftp.data.tracks import DataFormatError, TrackTable


def table(heading=True):
    return TrackTable(recording=np.array(["r1", "r1", "r1", "r2"]), vehicle_id=np.array([1, 1, 2, 7]),
                      t_s=np.array([0.0, 0.1, 0.1, 3.2]), x_m=np.array([1.23456, 2.0, -3.5, 10.0]),
                      y_m=np.array([0.5, 0.75, 100.0, -2.25]), lane=np.array([1, 2, -1, 3]),
                      heading_rad=np.array([1.5707963, np.nan, 0.25, -3.0]) if heading else None)


def test_written_tracks_read_back_to_the_written_precision(tmp_path):
    write_track_csv(tmp_path / "t.csv", table())
    lines = (tmp_path / "t.csv").read_text().splitlines()
    assert lines[0] == "recording,vehicle_id,t_s,x_m,y_m,lane,heading_rad"
    assert lines[1] == "r1,1,0.0,1.2346,0.5000,1,1.570796"
    back = read_track_csv(tmp_path / "t.csv")
    assert back.vehicle_id.tolist() == [1, 1, 2, 7] and back.lane.tolist() == [1, 2, -1, 3]
    assert np.allclose(back.x_m, [1.2346, 2.0, -3.5, 10.0]) and np.allclose(back.y_m, [0.5, 0.75, 100.0, -2.25])
    assert np.allclose(back.t_s, [0.0, 0.1, 0.1, 3.2]) and list(back.recording) == ["r1", "r1", "r1", "r2"]
    assert np.isnan(back.heading_rad[1]) and np.allclose(back.heading_rad[[0, 2, 3]], [1.570796, 0.25, -3.0])


def test_without_headings_there_is_no_heading_column(tmp_path):
    write_track_csv(tmp_path / "t.csv", table(heading=False))
    assert (tmp_path / "t.csv").read_text().splitlines()[0] == "recording,vehicle_id,t_s,x_m,y_m,lane"
    assert read_track_csv(tmp_path / "t.csv").heading_rad is None


def test_time_going_back_within_a_vehicle_names_the_line(tmp_path):
    f = tmp_path / "t.csv"
    f.write_text("vehicle_id,t_s,x_m,y_m\n1,0.0,0,0\n1,0.2,0,1\n2,0.0,5,0\n2,0.2,5,1\n2,0.1,5,2\n")
    with pytest.raises(DataFormatError, match=rf"^{f}: line 6: vehicle 2 time 0\.100 s does not increase after 0\.200 s"):
        read_track_csv(f)


def test_a_reader_error_is_a_data_format_error(tmp_path):
    f = tmp_path / "t.csv"
    f.write_text("vehicle_id,t_s,x_m\n1,0.0,0\n")
    with pytest.raises(DataFormatError, match="y_m"):
        read_track_csv(f)
