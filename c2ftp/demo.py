"""``c2ftp demo`` (the main job) and ``c2ftp predict`` (for integrators). Torch-free."""
from __future__ import annotations

import sys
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
    out = predict_bundle(bundle, test, steps=10, k=20, seed=0, show=False)  # chunked
    refined, means = out["refined"], out["means"]
    rep = build_report(test.fut, refined, out["samples"], means, test.hist, 10, 20,
                       coarse=(out["gauss"], out["probs"]), labels=(test.lat, test.lon))
    print(markdown(rep))

    print("\nlatency of one prediction (1 target, K = 20, 1 thread; median of "
          f"{a.repeats} calls after warm-up) on this CPU beside the paper's GPU figures:")
    lat = {}
    one = (test.hist[:1], test.nbrs[:1], test.nbrs_mask[:1])
    for tau in (3, 10, 15):
        pt = Predictor(bundle, steps=tau, k=20, threads=1, seed=0)
        for _ in range(3):
            pt.predict(*one)
        ts = []
        for _ in range(a.repeats):
            t0 = time.perf_counter()
            pt.predict(*one)
            ts.append((time.perf_counter() - t0) * 1e3)
        lat[tau] = float(np.median(ts))
        print(f"  tau = {tau:>2}: {lat[tau]:7.2f} ms   (paper: {PAPER_MS[tau]} ms)")

    # the integrator's path: raw tracks of one moment of the scene -> every vehicle
    t_now = float(np.round(np.median(tracks.t_s), 1))  # on the 10 Hz grid
    recent = (tracks.t_s <= t_now + 1e-6) & (tracks.t_s > t_now - 3.05)
    p = Predictor(bundle, steps=10, k=20, seed=0)
    tp = p.predict_tracks(tracks.vehicle_id[recent], tracks.t_s[recent], tracks.x_m[recent],
                          tracks.y_m[recent], tracks.lane[recent])
    print(f"\npredict_tracks at t = {t_now:.1f} s: {tp.vehicle_ids.size} vehicles with a full "
          f"history predicted, trajectories {list(tp.prediction.trajectories.shape)}")
    with atomic_dir(Path(a.out)) as tmp:
        atomic_write_json(tmp / "demo.json", {"metrics_test_vehicles": rep, "latency_ms_p50": lat,
                                              "paper_ms": PAPER_MS, "bundle": str(bundle)})
        try:
            from c2ftp.evaluation.plots import case_study, pick_cases
            idx = pick_cases(test.fut)
            case_study(tmp / "demo_predictions.png", test.hist[idx], test.fut[idx],
                       refined[idx], means[idx], nbrs=test.nbrs[idx], nbrs_mask=test.nbrs_mask[idx],
                       title="C2F-TP Edge on the embedded NGSIM sample (tau = 10, K = 20)")
        except ImportError:
            print("(no PNG: matplotlib is not installed; pip install 'c2ftp[train]' for plots)")
    print(f"wrote {a.out}/demo.json" + (f" and {a.out}/demo_predictions.png"
                                         if (Path(a.out) / 'demo_predictions.png').exists() else ""))


def run_predict(a) -> None:
    from c2ftp.data.track_csv import read_track_csv
    from c2ftp_runtime import InputError, Predictor
    fmt = a.format or {".json": "json", ".csv": "csv"}.get(Path(a.out).suffix, "npz")
    providers = a.providers.split(",") if getattr(a, "providers", None) else None
    p = Predictor(_bundle(a.bundle), steps=a.steps, k=a.k, seed=a.seed, threads=a.threads,
                  plausibility=not getattr(a, "no_plausibility", False), providers=providers)
    path = Path(a.input)
    if not path.exists():
        raise FileNotFoundError(f"{path}: input not found")
    extra = {}
    if path.suffix == ".npz":
        with np.load(path, allow_pickle=False) as z:
            missing = [k for k in ("hist", "nbrs", "nbrs_mask") if k not in z.files]
            if missing:
                raise InputError(f"{path}: missing arrays {missing}; expected hist, nbrs, nbrs_mask")
            out = p.predict(z["hist"], z["nbrs"], z["nbrs_mask"])
    elif path.suffix == ".csv":
        t = read_track_csv(path)
        tp = p.predict_tracks(t.vehicle_id, t.t_s, t.x_m, t.y_m, t.lane, heading_rad=t.heading_rad)
        out = tp.prediction
        extra = {"vehicle_id": tp.vehicle_ids, "origin_xy": tp.origin_xy, "forward_xy": tp.forward_xy,
                 "trajectories_xy": tp.trajectories_xy}
    else:
        raise InputError(f"{path}: suffix {path.suffix!r}; expected .npz (prepared samples) "
                         "or .csv (tracks: vehicle_id,t_s,x_m,y_m[,lane][,heading_rad])")
    write_prediction(Path(a.out), fmt, out, extra, p.spec.dt_s)
    print(f"wrote {a.out} ({fmt}): trajectories {list(out.trajectories.shape)} (m, target frame)", file=sys.stderr)


def write_prediction(path: Path, fmt: str, out, extra: dict, dt_s: float) -> None:
    """npz: every array; json: one object per target; csv: one row per (target, sample, step).
    Written atomically."""
    import io
    import json

    from c2ftp.io import atomic_write_bytes
    b, k, tf, _ = out.trajectories.shape
    ids = extra.get("vehicle_id", np.arange(b))
    if fmt == "npz":
        buf = io.BytesIO()
        np.savez(buf, trajectories=out.trajectories, mode_probs=out.mode_probs, coarse=out.coarse,
                 mode=out.mode, **extra)
        data = buf.getvalue()
    elif fmt == "json":
        targets = []
        for i in range(b):
            t = {"target": int(ids[i]) if "vehicle_id" in extra else i, "mode": int(out.mode[i]),
                 "mode_probs": [round(float(v), 6) for v in out.mode_probs[i]],
                 "trajectories_m": np.round(out.trajectories[i].astype(np.float64), 4).tolist()}
            if "origin_xy" in extra:
                t["origin_xy_m"] = [float(v) for v in extra["origin_xy"][i]]
                t["forward_xy"] = [float(v) for v in extra["forward_xy"][i]]
                t["trajectories_xy_m"] = np.round(extra["trajectories_xy"][i], 4).tolist()
            targets.append(t)
        data = json.dumps({"frame": "trajectories_m: target frame (x right of travel, y along travel, "
                                    "origin at the target now), metres; trajectories_xy_m: the input's frame",
                           "dt_s": dt_s, "shape": "[targets][K][25 steps][x, y]", "targets": targets}).encode()
    elif fmt == "csv":
        key = "vehicle_id" if "vehicle_id" in extra else "target"
        world = extra.get("trajectories_xy")
        lines = [f"{key},sample,step,t_s,x_m,y_m" + (",x_input_m,y_input_m" if world is not None else "")]
        for i in range(b):
            for s_ in range(k):
                for j in range(tf):
                    x, y = out.trajectories[i, s_, j]
                    row = f"{int(ids[i])},{s_},{j + 1},{dt_s * (j + 1):.2f},{x:.4f},{y:.4f}"
                    if world is not None:
                        row += f",{world[i, s_, j, 0]:.4f},{world[i, s_, j, 1]:.4f}"
                    lines.append(row)
        data = ("\n".join(lines) + "\n").encode()
    else:
        raise ValueError(f"format {fmt!r}; expected npz, json or csv")
    atomic_write_bytes(path, data)
