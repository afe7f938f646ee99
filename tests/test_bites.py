"""Tests that bite (issue 23, item 1): each pins one behaviour by construction, with inputs
where the plausible wrong implementation gives a different, hand-computed number:

a. minADE per sample (min over K of the mean over steps), not per step;
b. the min-of-K losses take their minimum over K, not over the batch;
c. parity's loop summary is the worst tau (max), not the best;
d. export refuses a loop error just above PARITY_TOL_M = 1e-4 m;
e. the metric NGSIM lane = floor(local_x / 3.66 m) + 1 on both sides of each boundary;
f. the split by vehicle is 70 / 10 / 20 % of vehicle ids within each recording.
"""
from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest


def _offset(fut, dist):
    """fut [N, T, 2], dist [N, K, T] -> samples [N, K, T, 2] at those distances from fut
    (each along its own fixed direction)."""
    dist = np.asarray(dist, np.float64)
    ang = np.arange(dist.size).reshape(dist.shape) * 0.7  # directions vary; only |.| matters
    d = np.stack([dist * np.cos(ang), dist * np.sin(ang)], -1)
    return np.asarray(fut, np.float64)[:, None] + d


# --- a. minADE per sample --------------------------------------------------------------

def test_min_ade_is_per_sample_not_per_step_with_crossing_samples():
    from c2ftp.metrics.trajectory import min_ade_fde
    # one horizon of 1 s = 5 steps. Agent 0: the samples cross, sample 0 is good early and
    # bad late, sample 1 the other way round; agent 1: no crossing.
    dist = np.array([[[0, 0, 0, 4, 4], [3, 3, 3, 0, 0]],    # per-sample means 1.6, 1.8
                     [[1, 1, 1, 1, 1], [2, 2, 2, 2, 2]]],   # 1.0, 2.0
                    np.float64)
    fut = np.random.default_rng(0).normal(0, 5, (2, 5, 2))
    ade, fde = min_ade_fde(_offset(fut, dist), fut, horizons=(1,))
    # per sample: mean(min(1.6, 1.8), min(1.0, 2.0)) = 1.3 (per step would give (0 + 1) / 2 = 0.5)
    assert ade == pytest.approx([1.3], abs=1e-12)
    # FDE at step 5: mean(min(4, 0), min(1, 2)) = 0.5
    assert fde == pytest.approx([0.5], abs=1e-12)


def test_min_ade_per_sample_at_every_default_horizon():
    from c2ftp.metrics.trajectory import min_ade_fde
    t = np.arange(25)
    # sample 0: 0 m for steps 1-12, then 2 m; sample 1: 1 m throughout
    dist = np.stack([np.where(t < 12, 0.0, 2.0), np.ones(25)])[None]
    fut = np.zeros((1, 25, 2))
    ade, fde = min_ade_fde(_offset(fut, dist), fut)
    # horizon h ends at step e = 5h: sample 0's mean is 2 (e - 12) / e for e > 12
    want_ade = [0.0, 0.0, min(1.0, 2 * 3 / 15), min(1.0, 2 * 8 / 20), min(1.0, 2 * 13 / 25)]
    assert want_ade == pytest.approx([0.0, 0.0, 0.4, 0.8, 1.0])  # (per step: 0, 0, 0.2, 0.4, 0.52)
    assert ade == pytest.approx(want_ade, abs=1e-12)
    assert fde == pytest.approx([0.0, 0.0, 1.0, 1.0, 1.0], abs=1e-12)


# --- b. min over K, not over the batch -------------------------------------------------

# B = 2 targets, K = 3 samples; per (b, k) ADE and FDE chosen so that the minimum over K
# (per row) and over the batch (per column) give different means
ADE = np.array([[1.0, 5.0, 6.0], [6.0, 2.0, 7.0]])  # min over K: 1, 2 -> 1.5; over B: 1, 2, 6 -> 3
FDE = np.array([[1.0, 4.0, 2.0], [3.0, 0.5, 6.0]])  # min over K: 1, 0.5 -> 0.75; over B: 1, 0.5, 2


def _batch_with(ade, fde):
    """pred [B, K, 4, 2], fut [B, 4, 2] (float64 torch): steps 1-3 at distance a, step 4 at
    f, with (3 a + f) / 4 = ade."""
    import torch
    a = (4 * ade - fde) / 3
    assert np.all(a > 0)
    dist = np.concatenate([np.repeat(a[..., None], 3, -1), fde[..., None]], -1)  # [B, K, 4]
    fut = np.random.default_rng(1).normal(0, 3, (2, 4, 2))
    return torch.from_numpy(_offset(fut, dist)), torch.from_numpy(fut)


def test_min_of_k_ade_minimum_over_k_not_batch():
    from c2ftp.losses.gaussian import min_of_k_ade
    pred, fut = _batch_with(ADE, FDE)
    assert float(min_of_k_ade(pred, fut)) == pytest.approx(1.5, abs=1e-9)  # not 3.0


def test_refine_objective_losses_minimum_over_k_not_batch():
    from c2ftp.training.objectives import RefineObjective
    pred, fut = _batch_with(ADE, FDE)
    t = RefineObjective.losses(None, pred, fut)  # uses no state of the module
    assert float(t["min_ade"]) == pytest.approx(1.5, abs=1e-9)   # over B: 3.0
    assert float(t["min_fde"]) == pytest.approx(0.75, abs=1e-9)  # over B: 3.5 / 3
    assert float(t["mean_ade"]) == pytest.approx(27 / 6, abs=1e-9)


# --- c. parity's loop summary: the worst tau ---------------------------------------------

def test_parity_loop_summary_is_the_worst_tau(tiny_bundle, monkeypatch):
    """One tau's reference (the middle one) off by 1 m: the summary must report it."""
    import c2ftp_export.parity as par
    from c2ftp_runtime.synthetic import scene_inputs
    run, bundle = tiny_bundle
    real = par.closed_form_refine

    def broken(denoiser, samples_m, chi, tau, *args):
        out = real(denoiser, samples_m, chi, tau, *args)
        return out + 1.0 if tau == 10 else out

    monkeypatch.setattr(par, "closed_form_refine", broken)
    rep = par.parity(run, bundle, *scene_inputs(3, seed=1), steps=(3, 10, 15), k=4)
    loop = {t: r["max_abs"] for t, r in rep["loop"].items()}
    assert loop["10"] == pytest.approx(1.0, abs=1e-3)
    assert loop["3"] < 1e-3 and loop["15"] < 1e-3
    assert rep["max_abs_loop_m"] == loop["10"]


# --- d. export's parity tolerance ------------------------------------------------------

def _export_with_loop_error(monkeypatch, tmp_path, err_m, graphs=None):
    import c2ftp_export.cli as cli
    man = SimpleNamespace(graphs={"coarse": {"bytes": 1}}, preset={"name": "edge"}, format_version="1.4")
    monkeypatch.setattr(cli, "export_bundle", lambda *a, **k: man)
    monkeypatch.setattr(cli, "parity_inputs", lambda data: (None, None, None))
    monkeypatch.setattr(cli, "parity", lambda *a, **k: {"max_abs_loop_m": err_m, "loop": {"10": {"max_abs": err_m}},
                                                        "graphs": graphs or {}})
    monkeypatch.setattr(cli, "format_report", lambda rep: "report")
    a = SimpleNamespace(checkpoint=str(tmp_path / "run"), out=str(tmp_path), metrics=None, check=True, data=None)
    cli.run_export(a)


def test_export_refuses_loop_error_just_above_1e4(monkeypatch, tmp_path):
    with pytest.raises(SystemExit, match="parity failed"):
        _export_with_loop_error(monkeypatch, tmp_path, 2e-4)


def test_export_refuses_a_nan_loop_error(monkeypatch, tmp_path):
    """A nan anywhere in the outputs makes the error nan, which no comparison with the tolerance
    catches unless it is written to fail on nan."""
    with pytest.raises(SystemExit, match="parity failed"):
        _export_with_loop_error(monkeypatch, tmp_path, float("nan"))
    with pytest.raises(SystemExit, match="parity failed: coarse.gauss not finite"):
        _export_with_loop_error(monkeypatch, tmp_path, 1e-6, graphs={"coarse.gauss": {"max_abs": float("nan")},
                                                                     "context": {"max_abs": 0.0}})


def test_export_accepts_loop_error_below_1e4(monkeypatch, tmp_path, capsys):
    _export_with_loop_error(monkeypatch, tmp_path, 9e-5)
    assert "parity ok" in capsys.readouterr().out


# --- e. the metric NGSIM lanes ---------------------------------------------------------

def test_ngsim_metric_lanes_on_both_sides_of_each_boundary(tmp_path):
    """lane = floor(local_x / 3.66) + 1 (12 ft lanes): 1-5 main, 6 auxiliary."""
    from c2ftp.data.ngsim_metric import read_ngsim_metric
    xs, want = [0.02], [1]
    for k in range(1, 6):  # the boundary between lane k and lane k + 1 at 3.66 k m
        xs += [3.66 * k - 0.02, 3.66 * k + 0.02]
        want += [k, k + 1]
    xs.append(3.66 * 6 - 0.02)
    want.append(6)
    period = 1118846978900
    rows = ["Vehicle_ID,Frame_ID,Total_Frames,Global_Time,local_x(m),local_y(m),v_Vel(m)"]
    for i, x in enumerate(xs):
        frame = 2463 + i
        rows.append(f"1002,{frame},{len(xs)},{period + 100 * frame},{x!r},{10.0 + i},11.5")
    p = tmp_path / "1002.csv"
    p.write_text("\n".join(rows) + "\n")
    tr = read_ngsim_metric(p)
    assert tr.lane.tolist() == want
    assert np.allclose(tr.x_m, xs) and set(tr.recording.tolist()) == {f"us101@{period}"}


# --- f. the split by vehicle, per recording -------------------------------------------

def test_split_by_vehicle_is_70_10_20_within_each_recording():
    from c2ftp.data.samples import SampleSet, split_masks
    # three recordings, disjoint vehicle-id ranges of different sizes, 1-3 samples per vehicle
    recs = {"us101@a": np.arange(1, 11), "us101@b": np.arange(101, 121), "us101@c": np.arange(1001, 1031)}
    rec, vid = [], []
    for r, ids in recs.items():
        for v in ids:
            n = 1 + int(v) % 3
            rec += [r] * n
            vid += [int(v)] * n
    rec, vid = np.array(rec), np.array(vid, np.int64)
    order = np.random.default_rng(3).permutation(len(vid))  # file order must not matter
    rec, vid = rec[order], vid[order]
    n = len(vid)
    z = np.zeros((n, 1, 2), np.float32)
    s = SampleSet(hist=z, fut=z, nbrs=np.zeros((n, 1, 1, 2), np.float32), nbrs_mask=np.zeros((n, 1), bool),
                  lat=np.zeros(n, np.int64), lon=np.zeros(n, np.int64), recording=rec, vehicle_id=vid,
                  t_s=np.zeros(n))
    m = split_masks(s, by="vehicle")
    assert np.all(m["train"].astype(int) + m["val"] + m["test"] == 1)  # each sample in one split
    for r, ids in recs.items():
        a, b = int(np.floor(0.7 * len(ids))), int(np.floor(0.8 * len(ids)))
        for name, part in (("train", ids[:a]), ("val", ids[a:b]), ("test", ids[b:])):
            got = np.unique(vid[m[name] & (rec == r)])
            assert got.tolist() == part.tolist(), (r, name)
    # 10 vehicles -> 7 / 1 / 2; 20 -> 14 / 2 / 4; 30 -> 21 / 3 / 6
    assert [len(np.unique(vid[m["val"] & (rec == r)])) for r in recs] == [1, 2, 3]


def test_a_failed_check_leaves_the_out_directory_as_it_was(monkeypatch, tmp_path):
    """export --check writes beside --out and moves the bundle in only once parity holds: a
    failed check leaves --out's old bundle untouched and adds nothing."""
    import c2ftp_export.cli as cli
    out = tmp_path / "bundle"
    out.mkdir()
    (out / "manifest.json").write_text("old")
    man = SimpleNamespace(graphs={"coarse": {"bytes": 1}}, preset={"name": "edge"}, format_version="1.7")

    def export(run, where, **kw):
        (where / "manifest.json").write_text("new")
        (where / "coarse.onnx").write_text("graph")
        return man
    monkeypatch.setattr(cli, "export_bundle", export)
    monkeypatch.setattr(cli, "parity_inputs", lambda data: (None, None, None))
    monkeypatch.setattr(cli, "format_report", lambda rep: "report")
    a = SimpleNamespace(checkpoint=str(tmp_path / "run"), out=str(out), metrics=None, check=True, data=None)
    monkeypatch.setattr(cli, "parity", lambda *a, **k: {"max_abs_loop_m": 2e-4, "loop": {"10": {"max_abs": 2e-4}}})
    with pytest.raises(SystemExit, match="not written"):
        cli.run_export(a)
    assert sorted(p.name for p in out.iterdir()) == ["manifest.json"] and (out / "manifest.json").read_text() == "old"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bundle"]  # no temporary directory left
    monkeypatch.setattr(cli, "parity", lambda *a, **k: {"max_abs_loop_m": 1e-6, "loop": {"10": {"max_abs": 1e-6}}})
    cli.run_export(a)
    assert (out / "manifest.json").read_text() == "new" and (out / "parity.json").exists() and (out / "coarse.onnx").exists()
