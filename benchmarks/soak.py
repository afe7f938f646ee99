"""Memory soak of the live runtime: real scenes played back to back through one
ScenePredictor for --minutes of recording time (each scene shifted in time after the one
before it, with --gap-s between so that its objects are forgotten, and its ids offset so that
none is reused), at a tracker's rate with jitter and dropouts; the report gives the tick
latency and the median RSS of each minute. Flat memory = the last minute's median within a
few MB of the second's (the first holds the imports and onnxruntime's arenas warming up).

    python benchmarks/soak.py --source commonroad ../shared/data/mona/east --minutes 10 \\
        --json models/edge/soak_mona.json
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from c2ftp.data.prepare import read_tracks
from c2ftp.data.tracks import TrackTable
from c2ftp.replay import replay
from c2ftp_runtime import Predictor, default_bundle
from c2ftp_runtime.io import atomic_write_json

FIELDS = ("recording", "vehicle_id", "t_s", "x_m", "y_m", "lane", "length_m", "width_m", "heading_rad")


def back_to_back(t: TrackTable, minutes: float, gap_s: float) -> TrackTable:
    """The recordings of ``t`` one after another (cycled until ``minutes``) as one recording."""
    recs = sorted(set(t.recording.tolist()))
    parts, t_next, id_next, i = [], 0.0, 0, 0
    while t_next < minutes * 60.0:
        m = t.recording == recs[i % len(recs)]
        p = {k: (getattr(t, k)[m].copy() if getattr(t, k) is not None else None) for k in FIELDS}
        p["t_s"] = p["t_s"] - p["t_s"].min() + t_next
        ids, inv = np.unique(p["vehicle_id"], return_inverse=True)
        p["vehicle_id"] = inv.astype(np.int64) + id_next
        p["recording"] = np.full(p["t_s"].shape, "soak")
        parts.append(p)
        t_next, id_next, i = float(p["t_s"].max()) + gap_s, id_next + ids.size, i + 1
    return TrackTable(**{k: (np.concatenate([p[k] for p in parts]) if parts[0][k] is not None else None)
                         for k in FIELDS})


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--source", required=True)
    ap.add_argument("paths", nargs="+")
    ap.add_argument("--bundle", default=None)
    ap.add_argument("--minutes", type=float, default=10.0)
    ap.add_argument("--gap-s", type=float, default=3.0)
    ap.add_argument("--rate-hz", type=float, default=10.0)
    ap.add_argument("--jitter-ms", type=float, default=10.0)
    ap.add_argument("--dropout", type=float, default=0.02)
    ap.add_argument("--json", required=True)
    a = ap.parse_args(argv)
    t = back_to_back(read_tracks(a.source, a.paths, show_progress=False), a.minutes, a.gap_s)
    p = Predictor(a.bundle or default_bundle(), threads=1)
    rep = replay(t, p, recording="soak", rate_hz=a.rate_hz, jitter_ms=a.jitter_ms, dropout=a.dropout,
                 cadence_hz=10.0, duration_s=a.minutes * 60.0, seed=0, show=True)
    rep["minutes"] = a.minutes
    per_min = rep["rss_mb"]["median_per_minute"]
    print(f"ticks {rep['ticks']}, tick ms p50 {rep['tick_ms']['p50']:.1f} p99 {rep['tick_ms']['p99']:.1f}; "
          f"RSS median per minute (MB): {', '.join(f'{v:.0f}' for v in per_min)}")
    atomic_write_json(Path(a.json), rep)
    return 0


if __name__ == "__main__":
    sys.exit(main())
