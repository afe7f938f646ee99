"""`c2ftp prepare` end to end on metric NGSIM CSVs written here (12 vehicles in 3 lanes at
10 Hz, known lengths): the summary it writes, the per-vehicle 70 / 10 / 20 split, the file
hashes, `--split all`, and each refusal (nothing written on one)."""
from __future__ import annotations

import hashlib
import json

import numpy as np
import pytest

from c2ftp.data.prepare import describe, expand_paths, prepare
from c2ftp.data.samples import SampleSet
from c2ftp.data.tracks import DataFormatError


def write_vehicles(d, seconds=10.0, n=12, period=7):
    """n vehicles, one CSV each (the source's layout), lane centres 1.83 + 3.66 k, 10 m/s."""
    d.mkdir(parents=True, exist_ok=True)
    frames = np.arange(1, int(seconds * 10) + 1)
    for v in range(1, n + 1):
        lines = ["Vehicle_ID,Frame_ID,Global_Time,local_x(m),local_y(m)"]
        for f in frames:
            x = 1.83 + 3.66 * (v % 3)
            y = 8.0 * v + 1.0 * f
            lines.append(f"{v},{f},{100 * f + period},{x:.3f},{y:.3f}")
        (d / f"{v}.csv").write_text("\n".join(lines) + "\n")
    return d


def write_recordings(d, recordings=5, n=2):
    """``recordings`` directories of write_vehicles (recording periods 1, 2, ..) -> their paths."""
    for period in range(1, recordings + 1):
        write_vehicles(d / f"r{period}", n=n, period=period)
    return sorted(d.iterdir())


def test_prepare_writes_splits_and_a_summary_by_vehicle(tmp_path):
    src = write_vehicles(tmp_path / "src")
    out = tmp_path / "out"
    s = prepare("ngsim-metric", [src], out, show_progress=False)
    assert sorted(p.name for p in out.iterdir()) == ["summary.json", "test.npz", "train.npz", "val.npz"]
    assert json.loads((out / "summary.json").read_text()) == s
    assert s["source"] == "ngsim-metric" and s["split"] == "by-vehicle" and s["track_rows"] == 12 * 100
    # 12 vehicles: floor(0.7 x 12) = 8 train, floor(0.8 x 12) - 8 = 1 val, 3 test
    assert [s["splits"][k]["vehicles"] for k in ("train", "val", "test")] == [8, 1, 3]
    # 10 s at 10 Hz: 50 steps on the 0.2 s grid, of which 50 - 15 - 25 anchor a full sample
    assert [s["splits"][k]["samples"] for k in ("train", "val", "test")] == [80, 10, 30]
    for k in ("train", "val", "test"):
        part = SampleSet.load(out / f"{k}.npz")
        d = s["splits"][k]
        assert d["samples"] == len(part) == describe(part)["samples"]
        assert sum(d["lat"].values()) == sum(d["lon"].values()) == len(part) and d["recordings"] == 1
    assert sorted(f["path"] for f in s["files"]) == sorted(str(p) for p in src.glob("*.csv"))
    f0 = s["files"][0]
    assert f0["sha256"] == hashlib.sha256(open(f0["path"], "rb").read()).hexdigest()
    assert s["seconds"] > 0


def test_split_all_keeps_every_sample_in_one_part(tmp_path):
    src = write_vehicles(tmp_path / "src", n=4)
    s = prepare("ngsim-metric", [src], tmp_path / "out", split="all", show_progress=False)
    assert list(s["splits"]) == ["all"] and s["split"] == "all" and s["splits"]["all"]["vehicles"] == 4
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == ["all.npz", "summary.json"]


def test_describe_counts_neighbours_and_an_empty_set(tmp_path):
    src = write_vehicles(tmp_path / "src", n=3)
    prepare("ngsim-metric", [src], tmp_path / "out", split="all", show_progress=False)
    s = SampleSet.load(tmp_path / "out" / "all.npz")
    d = describe(s)
    assert d["mean_neighbours"] == pytest.approx(float(s.nbrs_mask.sum(1).mean()))
    assert describe(s.subset(np.zeros(len(s), bool)))["mean_neighbours"] == 0.0


def test_refusals_name_what_is_wrong_and_write_nothing(tmp_path):
    with pytest.raises(DataFormatError, match=r"--split 'half'; expected 'by-vehicle' or 'all'"):
        prepare("ngsim-metric", [tmp_path], tmp_path / "o", split="half", show_progress=False)
    short = write_vehicles(tmp_path / "short", seconds=5.0, n=2)  # 5 s: never 3 s + 5 s
    with pytest.raises(DataFormatError, match="no samples: no vehicle has 3 s of history and 5 s of future"):
        prepare("ngsim-metric", [short], tmp_path / "o", show_progress=False)
    assert not (tmp_path / "o").exists()
    with pytest.raises(DataFormatError, match=r"unknown source 'kitti'; expected one of \['commonroad', 'highd', "):
        expand_paths("kitti", [tmp_path])
    (tmp_path / "empty").mkdir()
    with pytest.raises(DataFormatError, match=r"empty: no files matching \('\*\.xml',\) for --source commonroad"):
        expand_paths("commonroad", [tmp_path / "empty"])
    with pytest.raises(DataFormatError, match=r"gone\.csv: no such file or directory"):
        expand_paths("ngsim-metric", [tmp_path / "gone.csv"])
    with pytest.raises(DataFormatError, match="no input paths given"):
        expand_paths("ngsim-metric", [])
    one = tmp_path / "short" / "1.csv"
    assert expand_paths("ngsim-metric", [one, tmp_path / "short"]) == [one, one, tmp_path / "short" / "2.csv"]


def test_a_source_split_by_recording_keeps_each_recording_in_one_part(tmp_path, monkeypatch):
    """Five recordings of two vehicles each, split the way CommonRoad's scenes are (by
    recording, 70 / 10 / 20 %): 3 / 1 / 1 recordings, every one whole in its part."""
    from c2ftp.data import prepare as prep
    src = write_recordings(tmp_path / "src")
    monkeypatch.setitem(prep.SPLIT_BY, "ngsim-metric", "recording")
    s = prepare("ngsim-metric", src, tmp_path / "out", show_progress=False)
    assert s["split"] == "by-recording"
    assert [s["splits"][k]["recordings"] for k in ("train", "val", "test")] == [3, 1, 1]
    assert [s["splits"][k]["vehicles"] for k in ("train", "val", "test")] == [6, 2, 2]
    parts = [set(SampleSet.load(tmp_path / "out" / f"{k}.npz").recording.tolist()) for k in ("train", "val", "test")]
    assert not (parts[0] & parts[1] or parts[0] & parts[2] or parts[1] & parts[2])


def test_describe_counts_each_maneuver_class(tmp_path):
    src = write_vehicles(tmp_path / "src", n=2)
    prepare("ngsim-metric", [src], tmp_path / "out", split="all", show_progress=False)
    s = SampleSet.load(tmp_path / "out" / "all.npz")
    n = len(s)
    lat, lon = np.zeros(n, np.int64), np.zeros(n, np.int64)
    lat[:3], lon[:5] = [1, 2, 2], 1
    d = describe(SampleSet(**{**s.arrays(), "lat": lat, "lon": lon}))
    assert list(d["lat"].values()) == [n - 3, 1, 2] and list(d["lon"].values()) == [n - 5, 5]


def test_prepare_reports_progress_and_its_time(tmp_path, monkeypatch, capsys):
    """Progress bars by default (the files read, the recordings built: 5 of 5), none with
    show_progress=False; the summary's seconds are the wall time of the whole run, in ms."""
    from types import SimpleNamespace

    from c2ftp.data import prepare as prep
    src = write_recordings(tmp_path / "src", n=1)
    clock = iter([100.0, 102.34567])
    monkeypatch.setattr(prep, "time", SimpleNamespace(perf_counter=lambda: next(clock)))
    s = prepare("ngsim-metric", src, tmp_path / "out", split="all")
    err = capsys.readouterr().err
    read, build = err.split("build samples", 1)
    assert "read ngsim-metric" in read and "5/5" in read  # 5 files
    assert "5/5" in build.split("\r")[-1]  # 5 recordings, all built (the bar's last refresh)
    assert s["seconds"] == 2.346
    clock = iter([0.0, 1.0])
    prepare("ngsim-metric", src, tmp_path / "out2", split="all", show_progress=False)
    assert capsys.readouterr().err == ""
