"""`c2ftp demo` in-process on the shipped bundle and the embedded sample: what it writes
(demo.json with the test vehicles' report, a latency per tabulated schedule beside the
paper's, the plot) and what it says."""
from __future__ import annotations

import json

from c2ftp.cli import main
from c2ftp_runtime import DEFAULT_BUNDLE, load_manifest


def test_demo_writes_its_report_latency_and_plot(tmp_path, capsys):
    out = tmp_path / "demo"
    assert main(["demo", "--repeats", "2", "--out", str(out)]) == 0
    said = capsys.readouterr().out
    d = json.loads((out / "demo.json").read_text())
    schedules = sorted(load_manifest(DEFAULT_BUNDLE).diffusion.schedules)
    assert sorted(int(t) for t in d["latency_ms_p50"]) == schedules
    assert all(v > 0 for v in d["latency_ms_p50"].values())
    assert d["paper_ms"] == {"3": 186, "10": 269, "15": 288} and d["bundle"] == str(DEFAULT_BUNDLE)
    rep = d["metrics_test_vehicles"]
    m = load_manifest(DEFAULT_BUNDLE).diffusion
    assert rep["steps"] == m.default_steps and rep["k"] == m.k and rep["n_samples"] > 50
    # the shipped model beats constant velocity on the held-out vehicles of the sample
    assert rep["models"]["c2ftp"]["minFDE"][-1] < rep["models"]["cv"]["minFDE"][-1]
    assert "maneuver_accuracy" in rep and "nll" in rep["models"]["c2ftp_coarse"]
    assert (out / "demo_predictions.png").stat().st_size > 10_000
    assert f"evaluating the {rep['n_samples']} of the test-split vehicles" in said
    for tau in schedules:
        assert f"tau = {tau:>2}:" in said
    assert "(paper: 269 ms)" in said and "predict_tracks at t = " in said and "too short" in said
    assert f"wrote {out}/demo.json and {out}/demo_predictions.png" in said
    # what it evaluated: the embedded sample's test-split vehicles, seed 0, the bundle's tau and K
    import numpy as np

    from c2ftp import assets
    from c2ftp.data.samples import build_samples, split_masks
    from c2ftp.evaluation.cli import predict_bundle
    from c2ftp.metrics.trajectory import min_ade_fde, rmse_by_horizon
    tracks = assets.sample_tracks()
    assert f"bundle: {DEFAULT_BUNDLE}" in said
    assert (f"sample: {assets.SAMPLE_CSV.name}: {len(tracks)} rows, {np.unique(tracks.vehicle_id).size} vehicles"
            in said)
    s = build_samples(tracks)
    test = s.subset(split_masks(s, "vehicle")["test"])
    again = predict_bundle(DEFAULT_BUNDLE, test, steps=m.default_steps, k=m.k, seed=0, show=False)
    ade, fde = min_ade_fde(again["refined"], test.fut)
    assert rep["models"]["c2ftp"]["minADE"] == ade and rep["models"]["c2ftp"]["minFDE"] == fde
    assert rep["models"]["c2ftp_coarse"]["rmse"] == rmse_by_horizon(again["means"], test.fut)
    # the integrator's path: the scene at the median time of the sample, its last 3 s of rows
    from c2ftp_runtime import Predictor
    t_now = float(np.round(np.median(tracks.t_s), 1))
    recent = (tracks.t_s <= t_now + 1e-6) & (tracks.t_s > t_now - 3.05)
    tp = Predictor(DEFAULT_BUNDLE, seed=0).predict_tracks(tracks.vehicle_id[recent], tracks.t_s[recent], tracks.x_m[recent],
                                                         tracks.y_m[recent], tracks.lane[recent])
    full = int(np.sum(tp.status == "full"))
    assert (f"predict_tracks at t = {t_now:.1f} s: {tp.vehicle_ids.size} vehicles predicted ({full} with 3 s of "
            f"history, {tp.vehicle_ids.size - full} shorter), {tp.too_short_ids.size} too short") in said
    # one prediction takes more than 50 us and less than 10 s on any CPU: milliseconds, measured
    assert all(0.05 < v < 10_000 for v in d["latency_ms_p50"].values())
