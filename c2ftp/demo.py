"""``c2ftp demo``: the shipped bundle on the embedded NGSIM sample. Torch-free (``c2ftp predict``
is the runtime's, c2ftp_runtime.cli)."""
from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from c2ftp.io import atomic_dir, atomic_write_json

PAPER_MS = {3: 186, 10: 269, 15: 288}  # the paper's Table (authors' GPU timings)


def _bundle(arg):
    from c2ftp import assets
    return Path(arg) if arg else assets.bundle_dir()


def run_demo(a) -> None:
    from c2ftp import assets
    from c2ftp.data.samples import build_samples, split_masks
    from c2ftp.evaluation.report import build_report, markdown
    from c2ftp_runtime import Predictor

    bundle = _bundle(a.bundle)
    print(f"bundle: {bundle}")
    tracks = assets.sample_tracks()
    print(f"sample: {assets.SAMPLE_CSV.name}: {len(tracks)} rows, "
          f"{np.unique(tracks.vehicle_id).size} vehicles (NGSIM US-101, public domain)")
    s = build_samples(tracks)
    test = s.subset(split_masks(s, "vehicle")["test"])
    print(f"{len(s)} samples; evaluating the {len(test)} of the test-split vehicles (unseen in training)")
    from c2ftp.evaluation.cli import predict_bundle
    from c2ftp_runtime import load_manifest
    d = load_manifest(bundle).diffusion
    steps, k = d.default_steps, d.k  # the bundle's defaults
    out = predict_bundle(bundle, test, steps=steps, k=k, seed=0, show=False)  # chunked
    refined, means = out["refined"], out["means"]
    rep = build_report(test.fut, refined, out["samples"], means, test.hist, steps, k,
                       coarse=(out["gauss"], out["probs"]), labels=(test.lat, test.lon))
    print(markdown(rep))

    print(f"\nlatency of one prediction (1 target, K = {k}, 1 thread; median of "
          f"{a.repeats} calls after warm-up) on this CPU beside the paper's GPU figures:")
    lat = {}
    one = (test.hist[:1], test.nbrs[:1], test.nbrs_mask[:1])
    for tau in sorted(d.schedules):
        pt = Predictor(bundle, steps=tau, threads=1, seed=0)
        for _ in range(3):
            pt.predict(*one)
        ts = []
        for _ in range(a.repeats):
            t0 = time.perf_counter()
            pt.predict(*one)
            ts.append((time.perf_counter() - t0) * 1e3)
        lat[tau] = float(np.median(ts))
        paper = f"   (paper: {PAPER_MS[tau]} ms)" if tau in PAPER_MS else ""
        print(f"  tau = {tau:>2}: {lat[tau]:7.2f} ms{paper}")

    # the integrator's path: raw tracks of one moment of the scene -> every vehicle
    t_now = float(np.round(np.median(tracks.t_s), 1))  # on the 10 Hz grid
    recent = (tracks.t_s <= t_now + 1e-6) & (tracks.t_s > t_now - 3.05)
    p = Predictor(bundle, seed=0)
    tp = p.predict_tracks(tracks.vehicle_id[recent], tracks.t_s[recent], tracks.x_m[recent],
                          tracks.y_m[recent], tracks.lane[recent])
    full = int(np.sum(tp.status == "full"))
    print(f"\npredict_tracks at t = {t_now:.1f} s: {tp.vehicle_ids.size} vehicles predicted ({full} with 3 s of "
          f"history, {tp.vehicle_ids.size - full} shorter), {tp.too_short_ids.size} too short; trajectories "
          f"{list(tp.prediction.trajectories.shape)}")
    with atomic_dir(Path(a.out)) as tmp:
        atomic_write_json(tmp / "demo.json", {"metrics_test_vehicles": rep, "latency_ms_p50": lat,
                                              "paper_ms": PAPER_MS, "bundle": str(bundle)})
        try:
            from c2ftp.evaluation.plots import case_study, pick_cases
            idx = pick_cases(test.fut)
            case_study(tmp / "demo_predictions.png", test.hist[idx], test.fut[idx],
                       refined[idx], means[idx], nbrs=test.nbrs[idx], nbrs_mask=test.nbrs_mask[idx],
                       title=f"C2F-TP Edge on the embedded NGSIM sample (tau = {steps}, K = {k})")
        except ImportError:
            print("(no PNG: matplotlib is not installed; pip install 'c2ftp[train]' for plots)")
    print(f"wrote {a.out}/demo.json" + (f" and {a.out}/demo_predictions.png"
                                         if (Path(a.out) / 'demo_predictions.png').exists() else ""))
