"""``c2ftp replay``: a real recording played to a ScenePredictor as a tracker would publish it.

Each object list is stamped at a nominal rate (``rate_hz``) plus uniform jitter (+-``jitter_ms``);
each object is left out of a list with probability ``dropout`` (a missed detection); its
position is the recording's track at the list's time (linear between the recording's rows).
Every ``rate_hz / cadence_hz`` lists the predictor predicts; the tick's time (update + predict)
and the process's resident memory are recorded, and each prediction of a vehicle whose
recording reaches 5 s further is scored against it (minADE / minFDE at 5 s over the K samples,
caller's frame), by status. ``--video`` writes a GIF of the scene: every track of the
recording as the road (grey), the vehicles now, their last 3 s and their predicted samples.
``budget_ms``: the ScenePredictor's per-tick budget (runtime budget.py; ``ego_id``: the
recording's vehicle whose position is the ego's, its neighbours within ``near_m`` get the full
tau); the report says whether the ticks held it and which steps the objects got. ``lanes``: the
scene's lane map (c2ftp.data.commonroad.LaneMap, or a function recording -> LaneMap): each
object's lane paths, looked up from its position and heading in the list before the tick's clock
starts (the map is the caller's work), go to the predictor (runtime lane_paths.py); the report
counts the predictions whose samples followed them and scores them apart.
"""
from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from c2ftp.data.tracks import DataFormatError, TrackTable

HORIZON_S = 5.0


OBJECT_BINS = (8, 16, 32, 48, 64)


def _by_objects(ticks) -> dict:
    """Tick latency p50 / p99 (ms) over the ticks with at most 8, 16, 32, 48, 64 and more objects
    (cumulative bins, so "<= 32" answers a budget stated for scenes of up to 32 vehicles)."""
    n = np.array([r["objects"] for r in ticks])
    ms = np.array([r["ms"] for r in ticks])
    bins = [(f"<={hi}", n <= hi) for hi in OBJECT_BINS] + [(f">{OBJECT_BINS[-1]}", n > OBJECT_BINS[-1])]
    return {name: {"ticks": int(sel.sum()), "p50": float(np.percentile(ms[sel], 50)),
                   "p99": float(np.percentile(ms[sel], 99))} for name, sel in bins if sel.any()}


SIZE_BINS = ((1, 8), (9, 16), (17, 32), (33, 48), (49, 64), (65, None))


def _by_size(ticks) -> dict:
    """Tick latency p50 / p99 (ms) by scene size: ticks with 1-8, 9-16, 17-32, 33-48, 49-64 and
    more than 64 objects (disjoint bins)."""
    n = np.array([r["objects"] for r in ticks])
    ms = np.array([r["ms"] for r in ticks])
    out = {}
    for lo, hi in SIZE_BINS:
        sel = (n >= lo) & (n <= (hi if hi is not None else np.inf))
        if sel.any():
            out[f"{lo}-{hi}" if hi else f">{lo - 1}"] = {"ticks": int(sel.sum()), "p50": float(np.percentile(ms[sel], 50)),
                                                        "p99": float(np.percentile(ms[sel], 99))}
    return out


def _budget_report(ticks, budget_ms: float) -> dict:
    """Whether the ticks held the budget, and the steps the objects got."""
    ms = np.array([r["ms"] for r in ticks])
    steps = np.concatenate([r["steps"] for r in ticks if r["steps"].size]) if ticks else np.zeros(0, np.int64)
    tau = max((r["tau"] for r in ticks), default=0)
    p99 = float(np.percentile(ms, 99))
    return {"budget_ms": budget_ms, "held_p99": p99 <= budget_ms, "p99_ms": p99,
            "ticks_over": int((ms > budget_ms).sum()), "share_over": float((ms > budget_ms).mean()),
            "steps_mean": float(steps.mean()) if steps.size else None, "tau": tau,
            "share_full_tau": float((steps == tau).mean()) if steps.size else None,
            "share_coarse_only": float((steps == 0).mean()) if steps.size else None}


def _per_minute(ticks) -> list[float]:
    """Median RSS (MB) of the ticks in each minute of recording time, in order."""
    t0 = ticks[0]["t_s"]
    minute = np.array([int((r["t_s"] - t0) // 60) for r in ticks])
    rss = np.array([r["rss_mb"] for r in ticks])
    return [float(np.median(rss[minute == m])) for m in np.unique(minute)]


def _lists(t: TrackTable, rate_hz: float, jitter_s: float, dropout: float, duration_s: float | None, rng):
    """Yield (t_s, ids, x, y, lane, heading) object lists of one recording."""
    vids = np.unique(t.vehicle_id)
    by_v = {}
    for v in vids:
        m = t.vehicle_id == v
        o = np.argsort(t.t_s[m])
        by_v[int(v)] = {k: a[m][o] for k, a in (("t", t.t_s), ("x", t.x_m), ("y", t.y_m), ("lane", t.lane))}
        if t.heading_rad is not None:
            by_v[int(v)]["h"] = t.heading_rad[m][o]
    t0, t1 = float(t.t_s.min()), float(t.t_s.max())
    if duration_s:
        t1 = min(t1, t0 + duration_s)
    n = int(np.floor((t1 - t0) * rate_hz)) + 1
    last = -np.inf
    for k in range(n):
        ts = t0 + k / rate_hz + (rng.uniform(-jitter_s, jitter_s) if jitter_s else 0.0)
        ts = float(np.clip(ts, max(t0, last + 1e-6), t1))
        last = ts
        ids, xs, ys, lanes, heads = [], [], [], [], []
        for v, d in by_v.items():
            if not d["t"][0] <= ts <= d["t"][-1] or (dropout and rng.random() < dropout):
                continue
            ids.append(v)
            xs.append(np.interp(ts, d["t"], d["x"]))
            ys.append(np.interp(ts, d["t"], d["y"]))
            j = min(int(np.searchsorted(d["t"], ts)), d["t"].size - 1)
            lanes.append(int(d["lane"][j]))
            heads.append(float(d["h"][j]) if "h" in d else np.nan)
        yield ts, np.array(ids, np.int64), np.array(xs), np.array(ys), np.array(lanes, np.int64), np.array(heads)


def replay(tracks: TrackTable, predictor, recording: str | None = None, rate_hz: float = 10.0,
           jitter_ms: float = 0.0, dropout: float = 0.0, cadence_hz: float = 10.0,
           duration_s: float | None = 60.0, seed: int = 0, video: Path | None = None,
           show: bool = True, road=None, budget_ms: float | None = None, ego_id: int | None = None,
           near_m: float = 30.0, lanes=None) -> dict:
    from c2ftp.benchmark import resident_mb
    from c2ftp.progress import progress
    from c2ftp_runtime import ScenePredictor
    if rate_hz <= 0 or cadence_hz <= 0 or cadence_hz > rate_hz:
        raise DataFormatError(f"rate_hz={rate_hz}, cadence_hz={cadence_hz}; expected 0 < cadence_hz <= rate_hz")
    if not 0 <= dropout < 1 or jitter_ms < 0:
        raise DataFormatError(f"dropout={dropout}, jitter_ms={jitter_ms}; expected 0 <= dropout < 1, jitter >= 0")
    recs, counts = np.unique(tracks.recording, return_counts=True)
    rec = recording if recording is not None else str(recs[np.argmax(counts)])
    if rec not in set(recs.tolist()):
        raise DataFormatError(f"recording {rec!r} not in the input; found {recs.tolist()[:10]}")
    m = tracks.recording == rec
    t = TrackTable(**{k: (getattr(tracks, k)[m] if getattr(tracks, k) is not None else None)
                      for k in ("recording", "vehicle_id", "t_s", "x_m", "y_m", "lane", "length_m", "width_m",
                                "heading_rad")})
    rng = np.random.default_rng(seed)
    sp = ScenePredictor(predictor=predictor, budget_ms=budget_ms, near_m=near_m)
    every = max(1, int(round(rate_hz / cadence_hz)))
    ticks, errs, frames = [], {"full": [], "short": []}, []
    lanes = lanes(rec) if callable(lanes) else lanes
    along_lanes = []  # (minADE, minFDE) of the predictions with samples along their lane paths
    rss0 = resident_mb()
    gen = _lists(t, rate_hz, jitter_ms / 1e3, dropout, duration_s, rng)
    span = (min(duration_s or np.inf, float(t.t_s.max() - t.t_s.min()))) * rate_hz
    statuses = {"full": 0, "short": 0, "too_short": 0}
    truth = {int(v): None for v in np.unique(t.vehicle_id)}
    for v in truth:
        mv = t.vehicle_id == v
        o = np.argsort(t.t_s[mv])
        truth[v] = (t.t_s[mv][o], t.x_m[mv][o], t.y_m[mv][o])
    with progress(total=int(span) + 1, desc=f"replay {rec}", disable=not show) as bar:
        for k, (ts, ids, x, y, lane, head) in enumerate(gen):
            bar.update(1)
            paths = None
            if lanes is not None and k % every == 0:
                known = np.isfinite(head)
                paths = dict(zip(ids[known].tolist(), lanes.paths_many(x[known], y[known], head[known])))
            t_a = time.perf_counter()
            if ids.size:
                sp.update(ts, ids, x, y, heading_rad=head if np.any(~np.isnan(head)) else None,
                          lane=lane if np.any(lane >= 0) else None)
            if k % every or not len(sp):
                continue
            ego = None
            if ego_id is not None and np.any(ids == ego_id):
                j = int(np.flatnonzero(ids == ego_id)[0])
                ego = (float(x[j]), float(y[j]))
            out = sp.predict(ego_xy=ego, lane_paths=paths)
            ticks.append({"t_s": ts, "ms": (time.perf_counter() - t_a) * 1e3, "objects": int(out.ids.size),
                          "rss_mb": resident_mb(), "steps": out.steps[out.steps >= 0],
                          "tau": int(sp.predictor.steps)})
            for s_ in out.status:
                statuses[str(s_)] += 1
            if out.tracks is None:
                continue
            fut_t = ts + np.arange(1, 26) * 0.2
            xy = out.tracks.trajectories_xy  # [B, K, 25, 2], caller's frame (computed once)
            for i, v in enumerate(out.tracks.vehicle_ids):
                tv, xv, yv = truth[int(v)]
                if tv[-1] < fut_t[-1] - 1e-6:
                    continue
                gt = np.stack([np.interp(fut_t, tv, xv), np.interp(fut_t, tv, yv)], -1)
                d = np.linalg.norm(xy[i] - gt[None], axis=-1)  # [K, 25]
                errs[str(out.tracks.status[i])].append((float(d.mean(1).min()), float(d[:, -1].min())))
                if paths is not None and out.tracks.prediction.lane_path_samples[i]:
                    along_lanes.append(errs[str(out.tracks.status[i])][-1])
            if video is not None:
                frames.append((ts, ids.copy(), x.copy(), y.copy(), out.tracks.vehicle_ids.copy(),
                               xy.astype(np.float32)))
    if not ticks:
        raise DataFormatError(f"recording {rec!r}: no prediction tick (shorter than one list?)")
    ms = np.array([r["ms"] for r in ticks])
    rep = {"recording": rec, "rate_hz": rate_hz, "jitter_ms": jitter_ms, "dropout": dropout, "cadence_hz": cadence_hz,
           "ticks": len(ticks), "tick_ms": {"p50": float(np.percentile(ms, 50)), "p99": float(np.percentile(ms, 99)),
                                            "max": float(ms.max())},
           "tick_ms_by_objects": _by_objects(ticks), "tick_ms_by_size": _by_size(ticks),
           "objects_per_tick": {"mean": float(np.mean([r["objects"] for r in ticks])),
                                "max": int(max(r["objects"] for r in ticks))},
           "rss_mb": {"start": rss0, "end": ticks[-1]["rss_mb"], "max": float(max(r["rss_mb"] for r in ticks)),
                      "median_per_minute": _per_minute(ticks)},
           "status_counts": statuses, "threads": getattr(predictor, "threads", None),
           "budget": _budget_report(ticks, budget_ms) if budget_ms is not None else None,
           "accuracy_5s": {s_: ({"n": len(e), "minADE": float(np.mean([a for a, _ in e])),
                                 "minFDE": float(np.mean([b for _, b in e]))} if e else {"n": 0})
                           for s_, e in errs.items()}}
    if lanes is not None:
        rep["lane_paths"] = {"n": len(along_lanes), **({"minADE": float(np.mean([a for a, _ in along_lanes])),
                                                         "minFDE": float(np.mean([b for _, b in along_lanes]))}
                                                        if along_lanes else {})}
    if video is not None and frames:
        write_video(Path(video), t, frames, road=road(rec) if callable(road) else road)
        rep["video"] = str(video)
    return rep


def write_video(path: Path, t: TrackTable, frames, max_frames: int = 150, fps: int = 10, road=None) -> None:
    """GIF (written atomically): the map (``road``: polylines [P, 2] of lane bounds, e.g.
    c2ftp.data.commonroad.lane_bounds; else the recording's tracks stand for the road), the
    vehicles now, their predicted samples."""
    import tempfile

    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.animation import FuncAnimation, PillowWriter

    from c2ftp_runtime.io import atomic_write_bytes
    frames = frames[:: max(1, len(frames) // max_frames)]
    fig, ax = plt.subplots(figsize=(8, 6))
    if road:
        for line in road:
            ax.plot(line[:, 0], line[:, 1], lw=0.6, color="0.6", zorder=0)
        ax.set_xlim(np.min(t.x_m) - 5, np.max(t.x_m) + 5)
        ax.set_ylim(np.min(t.y_m) - 5, np.max(t.y_m) + 5)
    else:
        ax.scatter(t.x_m, t.y_m, s=0.2, c="0.85", zorder=0)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    dots = ax.scatter([], [], s=12, c="k", zorder=3)
    lines = []
    title = ax.set_title("")

    def draw(i):
        ts, ids, x, y, pids, traj = frames[i]
        dots.set_offsets(np.c_[x, y])
        for ln in lines:
            ln.remove()
        lines.clear()
        for j in range(len(pids)):
            for k in range(traj.shape[1]):
                (ln,) = ax.plot(traj[j, k, :, 0], traj[j, k, :, 1], lw=0.5, alpha=0.35, color=f"C{j % 10}", zorder=2)
                lines.append(ln)
        title.set_text(f"{t.recording[0]}  t = {ts:.1f} s  ({len(ids)} objects, {len(pids)} predicted)")
        return [dots, title, *lines]

    anim = FuncAnimation(fig, draw, frames=len(frames), blit=False)
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d) / "replay.gif"
        anim.save(str(tmp), writer=PillowWriter(fps=fps))
        data = tmp.read_bytes()
    plt.close(fig)
    atomic_write_bytes(path, data)
