"""c2ftp's subcommands hand what was asked to the code that does it (c2ftp/cli.py), on stand-ins
for the work itself: replay's predictor, map, report; the torch commands' refusal without
torch."""
from __future__ import annotations

import json
from pathlib import Path

import pytest

from c2ftp.cli import main


def test_replay_hands_its_settings_to_the_predictor_the_map_and_the_report(tmp_path, monkeypatch, capsys):
    import c2ftp.data.commonroad as cr
    import c2ftp.data.prepare as prep
    import c2ftp.replay as rp
    seen = {}
    monkeypatch.setattr(prep, "read_tracks", lambda source, paths, show_progress: seen.update(
        read=(source, list(paths), show_progress)) or "tracks")
    monkeypatch.setattr(cr, "lane_bounds", lambda paths, rec: seen.update(bounds=(list(paths), rec)) or ["line"])
    report = {"recording": "r", "ticks": 3, "tick_ms": {"p50": 1.0}, "tick_ms_by_objects": {}, "tick_ms_by_size": {},
              "objects_per_tick": {}, "rss_mb": {}, "status_counts": {}, "accuracy_5s": {}, "budget": None, "threads": 1,
              "video": "v"}

    def fake(tracks, p, **kw):
        seen.update(tracks=tracks, predictor=p, **kw)
        return report
    monkeypatch.setattr(rp, "replay", fake)
    out = tmp_path / "r.json"
    assert main(["replay", "--source", "commonroad", "a.xml", "b.xml", "--steps", "3", "--threads", "1", "--seed", "4",
                 "--video", str(tmp_path / "v.gif"), "--json", str(out), "--quiet", "--recording", "r",
                 "--rate-hz", "5", "--cadence-hz", "2.5", "--jitter-ms", "20", "--dropout", "0.1", "--duration-s", "30"]) == 0
    p = seen["predictor"]
    assert (p.steps, p.threads, p.seed) == (3, 1, 4)
    assert seen["read"] == ("commonroad", ["a.xml", "b.xml"], False) and seen["tracks"] == "tracks"
    assert (seen["recording"], seen["rate_hz"], seen["cadence_hz"], seen["jitter_ms"], seen["dropout"]) == ("r", 5.0, 2.5, 20.0, 0.1)
    assert (seen["duration_s"], seen["seed"], seen["show"], seen["video"]) == (30.0, 4, False, str(tmp_path / "v.gif"))
    assert seen["road"]("r") == ["line"] and seen["bounds"] == (["a.xml", "b.xml"], "r")
    printed = capsys.readouterr().out
    assert printed == json.dumps({k: report[k] for k in ("recording", "ticks", "tick_ms", "tick_ms_by_objects",
                                                         "tick_ms_by_size", "objects_per_tick", "rss_mb", "status_counts",
                                                         "accuracy_5s", "budget")}, indent=1) + "\n"
    assert json.loads(out.read_text()) == report  # the whole report, threads and video included
    seen.clear()
    assert main(["replay", "--source", "ngsim-metric", "x.csv", "--quiet"]) == 0
    assert seen["road"] is None and seen["duration_s"] == 60.0  # a map only from CommonRoad scenes with a video


@pytest.mark.parametrize("argv,what", [(["train", "coarse", "--data", "d", "--out", "o"], "train"),
                                       (["export", "--checkpoint", "c", "--out", "o"], "export"),
                                       (["bench", "--json", "b.json"], "bench")])
def test_the_torch_commands_name_themselves_without_torch(hide_import, capsys, argv, what):
    hide_import("torch")
    with pytest.raises(SystemExit, match=rf"^c2ftp {what} needs PyTorch"):
        main(argv)


@pytest.mark.parametrize("quiet", [True, False])
def test_prepare_hands_its_settings_to_prepare_and_prints_the_split_sizes(monkeypatch, capsys, quiet):
    import c2ftp.data.prepare as prep
    seen = []

    def fake(source, paths, out, split, show_progress):
        seen.append((source, list(paths), out, split, show_progress))
        return {"splits": {"train": {"samples": 7, "x": 1}, "test": {"samples": 2}}, "seconds": 1.26}
    monkeypatch.setattr(prep, "prepare", fake)
    argv = ["prepare", "--source", "highd", "a.csv", "b.csv", "--out", "o", "--split", "all"] + (["--quiet"] if quiet else [])
    assert main(argv) == 0
    assert seen == [("highd", ["a.csv", "b.csv"], Path("o"), "all", not quiet)]
    assert capsys.readouterr().out == '{"train": 7, "test": 2}\nwrote o in 1.3 s\n'
