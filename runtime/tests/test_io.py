"""The runtime's files (c2ftp_runtime/io.py): atomic writes that leave nothing half-written,
the track CSV reader's rules and each refusal with the line and column it names, and the
three prediction formats on a hand-made prediction. Torch-free."""
from __future__ import annotations

import json
import os
from types import SimpleNamespace

import numpy as np
import pytest

from c2ftp_runtime import InputError
from c2ftp_runtime.io import atomic_dir, atomic_write_bytes, atomic_write_json, read_tracks_csv, write_prediction


# --- atomic writes ------------------------------------------------------------------------

def test_atomic_dir_moves_every_file_in_on_success(tmp_path):
    out = tmp_path / "deep" / "out"
    with atomic_dir(out) as tmp:
        (tmp / "a.txt").write_text("a")
        (tmp / "sub").mkdir()
        (tmp / "sub" / "b.txt").write_text("b")
        assert not out.exists()  # nothing visible before success
    assert (out / "a.txt").read_text() == "a" and (out / "sub" / "b.txt").read_text() == "b"
    assert sorted(p.name for p in out.parent.iterdir()) == ["out"]  # the temporary directory is gone


def test_atomic_dir_leaves_the_output_as_it_was_on_failure(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    (out / "old.txt").write_text("old")
    with pytest.raises(RuntimeError, match="interrupted"):
        with atomic_dir(out) as tmp:
            (tmp / "old.txt").write_text("new")
            (tmp / "half.txt").write_text("x")
            raise RuntimeError("interrupted")
    assert sorted(p.name for p in out.iterdir()) == ["old.txt"] and (out / "old.txt").read_text() == "old"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]


def test_atomic_write_bytes_content_mode_and_failure(tmp_path):
    f = tmp_path / "d" / "e" / "x.bin"  # parents made as needed
    old = os.umask(0o022)
    try:
        atomic_write_bytes(f, b"abc")
    finally:
        os.umask(old)
    assert f.read_bytes() == b"abc" and (f.stat().st_mode & 0o777) == 0o644  # 0666 less the umask
    with pytest.raises(TypeError):
        atomic_write_bytes(f, "not bytes")
    assert f.read_bytes() == b"abc" and sorted(p.name for p in f.parent.iterdir()) == ["x.bin"]


def test_the_temporary_file_is_hidden_beside_the_target(tmp_path, monkeypatch):
    import tempfile
    seen = []
    real = tempfile.mkstemp

    def spy(**kw):
        seen.append(kw)
        return real(**kw)
    monkeypatch.setattr(tempfile, "mkstemp", spy)
    atomic_write_bytes(tmp_path / "x.bin", b"1")
    assert seen == [{"prefix": ".x.bin.", "dir": tmp_path}]  # same directory: os.replace stays atomic


def test_atomic_write_json_is_indented_with_a_final_newline(tmp_path):
    atomic_write_json(tmp_path / "a.json", {"k": [1, 2]})
    assert (tmp_path / "a.json").read_text() == '{\n  "k": [\n    1,\n    2\n  ]\n}\n'


# --- the track CSV ------------------------------------------------------------------------

def csv_file(tmp_path, text, name="tracks.csv"):
    f = tmp_path / name
    f.write_text(text, encoding="utf-8")
    return f


def test_header_in_any_case_order_and_spacing_with_blank_lines_and_optional_columns(tmp_path):
    f = csv_file(tmp_path, "\ufeff Y_M , T_S,heading_rad,Vehicle_ID,x_m,lane,recording\n"
                           "2.5,0.1,,7,1.25,3, rec A \n\n  ,  \n3.0,0.2,1.5,7,1.5,-1,recB\n")
    t = read_tracks_csv(f)
    assert t.vehicle_id.tolist() == [7, 7] and t.vehicle_id.dtype == np.int64
    assert t.t_s.tolist() == [0.1, 0.2] and t.x_m.tolist() == [1.25, 1.5] and t.y_m.tolist() == [2.5, 3.0]
    assert t.lane.tolist() == [3, -1] and t.lane.dtype == np.int64
    assert np.isnan(t.heading_rad[0]) and t.heading_rad[1] == 1.5
    assert t.recording.tolist() == ["rec A", "recB"]
    t = read_tracks_csv(csv_file(tmp_path, "vehicle_id,t_s,x_m,y_m,recording\n1,0,0,0,r1\n1,0.1,0,0\n", name="s.csv"))
    assert t.recording.tolist() == ["r1", ""]  # a row without the last column: no recording


def test_without_optional_columns(tmp_path):
    t = read_tracks_csv(csv_file(tmp_path, "vehicle_id,t_s,x_m,y_m\n1,0,0,0\n2,0,1,1\n", name="scene9.csv"))
    assert t.lane.tolist() == [-1, -1] and t.heading_rad is None and t.recording.tolist() == ["scene9", "scene9"]


def test_a_short_row_reads_a_missing_heading_as_none_and_a_missing_number_as_an_error(tmp_path):
    t = read_tracks_csv(csv_file(tmp_path, "vehicle_id,t_s,x_m,y_m,heading_rad\n1,0,0,0\n"))
    assert np.isnan(t.heading_rad[0])
    with pytest.raises(InputError, match=r"line 3: column y_m = ''; expected a number"):
        read_tracks_csv(csv_file(tmp_path, "vehicle_id,t_s,x_m,y_m\n1,0,0,0\n1,0.1,0\n"))


@pytest.mark.parametrize("text,match", [
    ("", r"empty file: expected a header vehicle_id,t_s,x_m,y_m\[,lane\]\[,heading_rad\] and rows"),
    (" , \n1,2\n", "empty file"),
    ("vehicle_id,t_s,x\n1,0,0\n", r"missing column\(s\) \['x_m', 'y_m'\]; found \['vehicle_id', 't_s', 'x'\]"),
    ("vehicle_id,t_s,x_m,y_m\n\n", "no data rows: expected at least one after the header"),
    ("vehicle_id,t_s,x_m,y_m\n1,0,0,0\n1,0.1,abc,0\n", r"line 3: column x_m = 'abc'; expected a number"),
    ("vehicle_id,t_s,x_m,y_m\n1.5,0,0,0\n", r"line 2: vehicle_id = 1\.5; expected an integer"),
    ("vehicle_id,t_s,x_m,y_m,lane\n1,0,0,0,2\n1,0.1,0,0,nan\n", r"line 3: lane = nan; expected an integer"),
    ("vehicle_id,t_s,x_m,y_m,lane\n1,0,0,0,2.25\n", r"line 2: lane = 2\.25; expected an integer"),
])
def test_each_refusal_names_the_file_and_what_is_wrong(tmp_path, text, match):
    f = csv_file(tmp_path, text)
    with pytest.raises(InputError, match=rf"^{tmp_path}/tracks\.csv: .*" + match):
        read_tracks_csv(f)


def test_unreadable_and_binary_files_are_refused(tmp_path):
    with pytest.raises(InputError, match=r"nope\.csv: cannot read: No such file or directory"):
        read_tracks_csv(tmp_path / "nope.csv")
    b = tmp_path / "b.csv"
    b.write_bytes(b"\xff\xfe\x00\x81binary")
    with pytest.raises(InputError, match=r"b\.csv: not a text file"):
        read_tracks_csv(b)


# --- prediction files ------------------------------------------------------------------------

def prediction(b=2, k=2, tf=3):
    traj = (np.arange(b * k * tf * 2, dtype=np.float32).reshape(b, k, tf, 2) / 8).astype(np.float32)
    probs = np.tile(np.array([0.5, 0.1, 0.1, 0.1, 0.1, 0.1], np.float64), (b, 1))
    probs[1, :2] = [0.4123456789, 0.1876543211]
    return SimpleNamespace(trajectories=traj, mode_probs=probs, coarse=np.zeros((b, 6, tf, 5), np.float32),
                           mode=np.array([0, 3]))


def test_unknown_format_is_refused(tmp_path):
    with pytest.raises(InputError, match=r"format 'xml'; expected one of \['npz', 'json', 'csv'\]"):
        write_prediction(tmp_path / "p", "xml", prediction(), {}, 0.2)
    assert not (tmp_path / "p").exists()


def test_npz_holds_every_array_and_the_extras(tmp_path):
    p = prediction()
    write_prediction(tmp_path / "p.npz", "npz", p, {"vehicle_id": np.array([11, 12])}, 0.2)
    with np.load(tmp_path / "p.npz") as z:
        assert sorted(z.files) == ["coarse", "kinematic_samples", "lane_path_samples", "mode", "mode_probs",
                                   "trajectories", "vehicle_id"]
        assert z["kinematic_samples"].tolist() == [0, 0] and z["lane_path_samples"].tolist() == [0, 0]  # not said
        assert np.array_equal(z["trajectories"], p.trajectories) and z["vehicle_id"].tolist() == [11, 12]
        assert np.array_equal(z["mode_probs"], p.mode_probs) and np.array_equal(z["coarse"], p.coarse)
        assert z["mode"].tolist() == [0, 3]


def test_npz_and_json_say_where_each_targets_samples_came_from(tmp_path):
    p = prediction()
    p.kinematic, p.lane_path_samples = np.array([5, 0]), np.array([0, 8])
    write_prediction(tmp_path / "p.npz", "npz", p, {}, 0.2)
    with np.load(tmp_path / "p.npz") as z:
        assert z["kinematic_samples"].tolist() == [5, 0] and z["lane_path_samples"].tolist() == [0, 8]
        assert z["kinematic_samples"].dtype == np.int64
    write_prediction(tmp_path / "p.json", "json", p, {}, 0.2)
    t = json.loads((tmp_path / "p.json").read_text())["targets"]
    assert [(d["kinematic_samples"], d["lane_path_samples"]) for d in t] == [(5, 0), (0, 8)]


def test_json_by_target_index_or_vehicle_with_its_frame(tmp_path):
    p = prediction()
    write_prediction(tmp_path / "a.json", "json", p, {}, 0.2)
    a = json.loads((tmp_path / "a.json").read_text())
    assert a["dt_s"] == 0.2 and [t["target"] for t in a["targets"]] == [0, 1] and a["targets"][1]["mode"] == 3
    assert a["targets"][0]["mode_probs"] == [0.5, 0.1, 0.1, 0.1, 0.1, 0.1]
    assert a["targets"][1]["trajectories_m"][1][2] == [2.75, 2.875] and "origin_xy_m" not in a["targets"][0]
    assert a["targets"][1]["mode_probs"][:2] == [0.412346, 0.187654]  # 6 decimals
    q = prediction()
    q.trajectories[0, 0, 0] = [0.123456, -1.987654]
    write_prediction(tmp_path / "c.json", "json", q, {}, 0.2)
    assert json.loads((tmp_path / "c.json").read_text())["targets"][0]["trajectories_m"][0][0] == [0.1235, -1.9877]
    world = p.trajectories.astype(np.float64) + 100.123456
    extra = {"vehicle_id": np.array([11, 12]), "origin_xy": np.array([[1.0, 2.0], [3.0, 4.0]]),
             "forward_xy": np.array([[0.0, 1.0], [1.0, 0.0]]), "trajectories_xy": world}
    write_prediction(tmp_path / "b.json", "json", p, extra, 0.2)
    b = json.loads((tmp_path / "b.json").read_text())["targets"]
    assert [t["target"] for t in b] == [11, 12] and b[1]["origin_xy_m"] == [3.0, 4.0] and b[1]["forward_xy"] == [1.0, 0.0]
    assert b[0]["trajectories_xy_m"][0][0] == [100.1235, 100.2485]


def test_csv_one_row_per_target_sample_and_step(tmp_path):
    p = prediction()
    write_prediction(tmp_path / "a.csv", "csv", p, {}, 0.2)
    lines = (tmp_path / "a.csv").read_text().splitlines()
    assert lines[0] == "target,sample,step,t_s,x_m,y_m" and len(lines) == 1 + 2 * 2 * 3
    assert lines[1] == "0,0,1,0.20,0.0000,0.1250" and lines[-1] == "1,1,3,0.60,2.7500,2.8750"
    extra = {"vehicle_id": np.array([11, 12]), "trajectories_xy": p.trajectories + 10.0}
    write_prediction(tmp_path / "b.csv", "csv", p, extra, 0.1)
    lines = (tmp_path / "b.csv").read_text().splitlines()
    assert lines[0] == "vehicle_id,sample,step,t_s,x_m,y_m,x_input_m,y_input_m"
    assert lines[-1] == "12,1,3,0.30,2.7500,2.8750,12.7500,12.8750"
