"""`c2ftp evaluate` wired end to end on the untrained bundle and a small written split: the
report is the bundle's own samples scored at the asked tau, K and seed, the grid comes from
--grid-val, several seeds are aggregated, the plot is drawn once, the JSON is written."""
from __future__ import annotations

import json
import re

import numpy as np
import pytest

from c2ftp.cli import build_parser, main
from c2ftp.evaluation import cli as ev
from c2ftp.metrics.trajectory import min_ade_fde

from .test_stages import write_splits


@pytest.fixture(scope="module")
def npz(tmp_path_factory):
    return write_splits(tmp_path_factory.mktemp("eval"), test=12, val=20)


def args(*argv):
    return build_parser().parse_args(["evaluate", *argv])


def test_report_is_the_bundles_samples_at_the_asked_tau_k_and_seed(tiny_bundle, npz):
    _, bundle = tiny_bundle
    a = args("--bundle", str(bundle), "--data", str(npz / "test.npz"), "--steps", "3", "--k", "4", "--seed", "2",
             "--grid-val", str(npz / "val.npz"))
    rep = ev.evaluate(a, show=False)
    s = ev.load_eval_samples(a)
    out = ev.predict_bundle(bundle, s, 3, 4, 2, False)
    ade, fde = min_ade_fde(out["refined"], s.fut)
    assert (rep["steps"], rep["k"]) == (3, 4)
    assert rep["models"]["c2ftp"]["minADE"] == pytest.approx(ade) and rep["models"]["c2ftp"]["minFDE"] == pytest.approx(fde)
    assert rep["evaluated"]["samples"] == 12 and rep["evaluated"]["split"] == "as given"
    assert rep["evaluated"]["inputs"] == [str(npz / "test.npz")]
    m = json.loads((bundle / "manifest.json").read_text())
    assert rep["evaluated"]["bundle"]["graphs_sha256"] == {r: g["sha256"] for r, g in m["graphs"].items()}
    from c2ftp.data.samples import SampleSet
    from c2ftp.metrics.kinematic_grid import choose_grid
    v = SampleSet.load(npz / "val.npz")
    best, _ = choose_grid(v.hist, v.fut, 0.2)
    assert rep["cv_grid"]["spec"] == best.to_dict() and rep["cv_grid"]["chosen_on"] == "validation split"


def test_defaults_are_the_bundles_tau_and_k(tiny_bundle, npz):
    _, bundle = tiny_bundle
    d = json.loads((bundle / "manifest.json").read_text())["diffusion"]
    assert ev.resolve_steps_k(args("--bundle", str(bundle), "--data", "x")) == (d["default_steps"], d["k"])
    assert ev.resolve_steps_k(args("--bundle", str(bundle), "--data", "x", "--steps", "3", "--k", "5")) == (3, 5)


def test_several_seeds_are_aggregated_and_the_plot_drawn_once(tiny_bundle, npz, tmp_path, monkeypatch, capsys):
    _, bundle = tiny_bundle
    drawn = []
    monkeypatch.setattr(ev, "case_study", lambda path, *a, **k: drawn.append((path, k["title"])))
    out = tmp_path / "r.json"
    assert main(["evaluate", "--bundle", str(bundle), "--data", str(npz / "test.npz"), "--steps", "3", "--k", "4",
                 "--seeds", "0,1", "--json", str(out), "--plot", str(tmp_path / "p.png")]) == 0
    said = capsys.readouterr().out
    assert "sampling seeds [0, 1]: the table shows their mean" in said
    assert f"evaluated 12 samples (split: as given) of {npz / 'test.npz'}" in said and f"wrote {out}" in said
    assert drawn == [(str(tmp_path / "p.png"), "C2F-TP, tau = 3, K = 4")]
    rep = json.loads(out.read_text())
    one = [ev.evaluate(args("--bundle", str(bundle), "--data", str(npz / "test.npz"), "--steps", "3", "--k", "4",
                            "--seed", str(sd)), show=False)["models"]["c2ftp"]["minFDE"][-1] for sd in (0, 1)]
    assert rep["models"]["c2ftp"]["minFDE"][-1] == pytest.approx(np.mean(one))
    assert rep["seeds"] == [0, 1] and len(rep["spread"]["c2ftp"]["minFDE"]["per_seed"]) == 2
    assert "sampling_seed" not in rep["evaluated"]


def test_one_seed_is_its_report_without_a_spread(tiny_bundle, npz, tmp_path, capsys):
    _, bundle = tiny_bundle
    out = tmp_path / "r.json"
    for seed in (["--seed", "1"], ["--seeds", "1"]):  # --seeds with one seed: that seed's own report
        assert main(["evaluate", "--bundle", str(bundle), "--data", str(npz / "test.npz"), "--steps", "3", "--k", "4",
                     *seed, "--json", str(out)]) == 0
        rep = json.loads(out.read_text())
        assert "seeds" not in rep and "spread" not in rep and "sampling seeds" not in capsys.readouterr().out
        assert rep["evaluated"]["sampling_seed"] == 1


def test_raw_files_are_split_as_their_source_is(tmp_path, monkeypatch):
    """--source PATHS --split: the samples of that split, by the source's rule (here by
    recording, as CommonRoad's scenes: five recordings -> one in val), test by default."""
    from c2ftp.data import prepare as prep

    from .test_prepare import write_recordings
    paths = [str(p) for p in write_recordings(tmp_path / "src")]
    monkeypatch.setitem(prep.SPLIT_BY, "ngsim-metric", "recording")
    val = ev.load_eval_samples(args("--bundle", "b", "--source", "ngsim-metric", *paths, "--split", "val"))
    test = ev.load_eval_samples(args("--bundle", "b", "--source", "ngsim-metric", *paths))
    allp = ev.load_eval_samples(args("--bundle", "b", "--source", "ngsim-metric", *paths, "--split", "all"))
    assert np.unique(val.recording).size == 1 and np.unique(test.recording).size == 1
    assert set(val.recording.tolist()).isdisjoint(test.recording.tolist()) and len(allp) == 5 * len(val)


def test_an_empty_split_is_refused_and_one_sample_is_evaluated(tiny_bundle, npz, tmp_path):
    from c2ftp.data.samples import SampleSet
    from c2ftp.data.tracks import DataFormatError
    _, bundle = tiny_bundle
    s = SampleSet.load(npz / "test.npz")
    for n in (0, 1):
        np.savez(tmp_path / f"s{n}.npz", **s.subset(np.arange(n)).arrays())
    with pytest.raises(DataFormatError, match="no samples to evaluate"):
        ev.evaluate(args("--bundle", str(bundle), "--data", str(tmp_path / "s0.npz")), show=False)
    rep = ev.evaluate(args("--bundle", str(bundle), "--data", str(tmp_path / "s1.npz"), "--steps", "3", "--k", "4"), show=False)
    assert rep["evaluated"]["samples"] == 1


def test_a_checkpoint_without_torch_names_the_option(hide_import):
    from c2ftp.extras import MissingExtra
    hide_import("torch")
    with pytest.raises(MissingExtra, match=r"c2ftp evaluate --checkpoint needs PyTorch"):
        ev.evaluate(args("--checkpoint", "run", "--data", "x.npz"), show=False)


def test_the_checks_line_and_the_papers_note_are_printed(tiny_bundle, npz, capsys, monkeypatch):
    from c2ftp.evaluation.report import PAPER_NOTE, summary_ok
    _, bundle = tiny_bundle
    a = args("--bundle", str(bundle), "--data", str(npz / "test.npz"), "--steps", "3", "--k", "4")
    assert main(["evaluate", "--bundle", str(bundle), "--data", str(npz / "test.npz"), "--steps", "3", "--k", "4"]) == 0
    said = capsys.readouterr().out
    ok = summary_ok(ev.evaluate(a, show=False))
    assert "checks: " + ", ".join(f"{k} {'yes' if v else 'NO'}" for k, v in ok.items()) in said
    assert PAPER_NOTE in said
    # both words (an untrained bundle's checks on random walks need not mix them)
    monkeypatch.setattr(ev, "summary_ok", lambda rep: {"first": True, "second": False})
    assert main(["evaluate", "--bundle", str(bundle), "--data", str(npz / "test.npz"), "--steps", "3", "--k", "4"]) == 0
    assert "checks: first yes, second NO" in capsys.readouterr().out


def test_a_checkpoint_run_scores_its_own_vanilla_lstm_and_shows_progress(npz, tmp_path, capsys):
    """--checkpoint RUN: RUN/vlstm.pt is the learned baseline when present (scored as its own
    predictions), a note when not; the progress bar shows unless asked not to."""
    from c2ftp.config import get_preset
    from c2ftp.training import checkpoint

    from .test_evaluation_cli import vlstm_ckpt
    run = checkpoint.save_untrained_run(tmp_path / "run", get_preset("edge"))
    a = args("--checkpoint", str(run), "--data", str(npz / "test.npz"), "--steps", "2", "--k", "3")
    rep = ev.evaluate(a, show=True)
    assert "evaluate" in capsys.readouterr().err and "vlstm" not in rep["models"]
    assert "vlstm.pt not found" in json.dumps(rep)
    vlstm_ckpt(run / "vlstm.pt")
    rep = ev.evaluate(a, show=False)
    assert capsys.readouterr().err == ""
    from c2ftp.data.samples import SampleSet
    from c2ftp.metrics.trajectory import rmse_by_horizon
    s = SampleSet.load(npz / "test.npz")
    want = rmse_by_horizon(ev.predict_vlstm(run / "vlstm.pt", s), s.fut)
    assert rep["models"]["vlstm"]["rmse"] == pytest.approx(list(want))


def test_bundle_mode_hands_its_options_to_the_runtime_and_scores_a_given_vlstm(tiny_bundle, npz, tmp_path, monkeypatch, capsys):
    """--bundle: show, --threads, --no-plausibility, --placement and --noise reach
    predict_bundle; --vlstm FILE is scored as its own predictions, its absence (or torch's) is
    a note in the report and one stderr line."""
    from c2ftp.data.samples import SampleSet
    from c2ftp.metrics.trajectory import rmse_by_horizon

    from .test_evaluation_cli import vlstm_ckpt
    _, bundle = tiny_bundle
    real, seen = ev.predict_bundle, []

    def spy(*a, **kw):
        seen.append((a, kw))
        return real(*a, **kw)
    monkeypatch.setattr(ev, "predict_bundle", spy)
    base = ["--bundle", str(bundle), "--data", str(npz / "test.npz"), "--steps", "3", "--k", "4"]
    rep = ev.evaluate(args(*base, "--threads", "1", "--no-plausibility", "--placement", "top_mode",
                           "--noise", "independent"), show=False)
    (a, kw), = seen
    assert a[5] is False and kw == {"threads": 1, "plausibility": False, "placement": "top_mode", "noise": "independent",
                                    "lane_paths": None}
    assert rep["notes"]["vlstm"].startswith("skipped: no --vlstm checkpoint given")
    assert capsys.readouterr().err.strip() == "vlstm baseline " + rep["notes"]["vlstm"]
    ev.evaluate(args(*base), show=True)
    assert seen[-1][0][5] is True and seen[-1][1] == {"threads": None, "plausibility": True, "placement": None, "noise": None,
                                                  "lane_paths": None}
    vlstm_ckpt(tmp_path / "v.pt")
    rep = ev.evaluate(args(*base, "--vlstm", str(tmp_path / "v.pt")), show=False)
    s = SampleSet.load(npz / "test.npz")
    assert rep["models"]["vlstm"]["rmse"] == pytest.approx(list(rmse_by_horizon(ev.predict_vlstm(tmp_path / "v.pt", s), s.fut)))
    assert "notes" not in rep
    monkeypatch.setattr(ev, "predict_vlstm", lambda *a: (_ for _ in ()).throw(ImportError("no torch")))
    rep = ev.evaluate(args(*base, "--vlstm", str(tmp_path / "v.pt")), show=False)
    assert rep["notes"]["vlstm"] == "skipped: the vanilla-LSTM baseline needs torch (pip install 'c2ftp[train]')"


def test_predict_bundle_builds_the_predictor_it_was_asked_for(tiny_bundle, npz, monkeypatch):
    import c2ftp_runtime
    from c2ftp.data.samples import SampleSet
    _, bundle = tiny_bundle
    real, made = c2ftp_runtime.Predictor, []

    class Spy(real):
        def __init__(self, *a, **kw):
            made.append(kw)
            super().__init__(*a, **kw)
    monkeypatch.setattr(c2ftp_runtime, "Predictor", Spy)
    s = SampleSet.load(npz / "test.npz")
    ev.predict_bundle(bundle, s, 3, 4, 7, False, threads=1, plausibility=False, providers=["CPUExecutionProvider"],
                      placement="top_mode", noise="independent")
    ev.predict_bundle(bundle, s, 3, 4, 7, False)
    assert made[0] == {"steps": 3, "k": 4, "seed": 7, "threads": 1, "plausibility": False,
                       "providers": ["CPUExecutionProvider"], "placement": "top_mode", "noise": "independent"}
    assert made[1] == {"steps": 3, "k": 4, "seed": 7, "threads": None, "plausibility": True, "providers": None,
                       "placement": None, "noise": None}


def test_bundle_evaluation_progress_wta_peer_plot_and_provenance(tiny_bundle, npz, tmp_path, monkeypatch, capsys):
    """predict_bundle's bar (12 samples in chunks of 5: 3 of 3, none with show=False); --wta
    FILE scored as the peer; the case figure gets the neighbours; the bundle directory named."""
    from c2ftp.data.samples import SampleSet

    from .test_evaluation_cli import wta_ckpt
    _, bundle = tiny_bundle
    s = SampleSet.load(npz / "test.npz")
    ev.predict_bundle(bundle, s, 3, 4, 0, True, chunk=5)
    assert re.search(r"3/3(?![.0-9])", capsys.readouterr().err.split("\r")[-1])  # an integer total
    ev.predict_bundle(bundle, s, 3, 4, 0, False, chunk=5)
    assert capsys.readouterr().err == ""
    drawn = []
    monkeypatch.setattr(ev, "case_study", lambda path, *a, **k: drawn.append(k))
    rep = ev.evaluate(args("--bundle", str(bundle), "--data", str(npz / "test.npz"), "--steps", "3", "--k", "4",
                           "--wta", str(wta_ckpt(tmp_path / "w.pt", 1)), "--plot", str(tmp_path / "p.png")), show=False)
    assert "wta_mlp" in rep["models"] and rep["evaluated"]["bundle"]["dir"] == str(bundle)
    idx = ev.pick_cases(s.fut)
    assert np.array_equal(drawn[0]["nbrs"], s.nbrs[idx]) and np.array_equal(drawn[0]["nbrs_mask"], s.nbrs_mask[idx])


def test_lane_paths_from_the_samples_scenes_reach_the_runtime(tmp_path):
    """--lane-paths: each sample's lanes from the real MONA scene it was cut from
    (scene_lanes.window_lane_paths) go to the runtime; the report is the runtime's output with
    them, says how many samples had a lanelet, and a torch checkpoint or a folder without the
    samples' scenes is refused by name."""
    from c2ftp.data.commonroad import read_commonroad
    from c2ftp.data.samples import build_recording
    from c2ftp.data.tracks import DataFormatError
    from c2ftp.evaluation.scene_lanes import window_lane_paths
    from c2ftp_runtime import DEFAULT_BUNDLE
    from tests.conftest import SHARED, need
    f = need(SHARED / "data" / "mona" / "east") / "C-DEU_MONAEast-2_1200_T-1279.xml"
    t = read_commonroad(f)
    s = build_recording(str(t.recording[0]), t.vehicle_id, t.t_s, t.x_m, t.y_m, t.lane, heading_rad=t.heading_rad)
    s = s.subset(np.arange(0, len(s), max(1, len(s) // 120)))
    np.savez(tmp_path / "mona.npz", **s.arrays())
    base = ("--bundle", str(DEFAULT_BUNDLE), "--data", str(tmp_path / "mona.npz"), "--steps", "1", "--threads", "1")
    rep = ev.evaluate(args(*base, "--lane-paths", str(f.parent)), show=False)
    plain = ev.evaluate(args(*base), show=False)
    paths, info = window_lane_paths(s, [f.parent])
    want = ev.predict_bundle(DEFAULT_BUNDLE, s, 1, 20, 0, False, threads=1, lane_paths=paths)["refined"]
    _, fde = min_ade_fde(want, s.fut)
    assert rep["models"]["c2ftp"]["minFDE"] == pytest.approx(fde)
    assert rep["models"]["c2ftp"]["minFDE"] != plain["models"]["c2ftp"]["minFDE"]  # some lanes curve here
    assert rep["models"]["cv"] == plain["models"]["cv"]
    assert rep["evaluated"]["lane_paths"] == {"scenes": str(f.parent), **info} and "lane_paths" not in plain["evaluated"]
    with pytest.raises(DataFormatError, match="--lane-paths goes with --bundle"):
        ev.evaluate(args("--checkpoint", "run", "--data", str(tmp_path / "mona.npz"), "--lane-paths", str(f.parent)),
                    show=False)
    (tmp_path / "empty").mkdir()
    (tmp_path / "empty" / "other.xml").write_text(f.read_text().replace(str(t.recording[0]).split("/")[-1], "ZZZ"))
    with pytest.raises(DataFormatError, match="none of the .* samples' recordings is a scene there"):
        ev.evaluate(args(*base, "--lane-paths", str(tmp_path / "empty")), show=False)
