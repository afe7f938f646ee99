"""The project's own plain track CSV (what `c2ftp predict --input` reads and the embedded
sample uses): header ``vehicle_id,t_s,x_m,y_m`` + optional ``lane`` (ids ascending to the
right of travel), ``heading_rad`` (direction of travel, radians counter-clockwise from +x,
e.g. the lane direction from a map) and ``recording``. Metres and seconds in any planar
frame; without headings each target's frame comes from its own motion (docs/FRAMES.md)."""
from __future__ import annotations

import csv
from pathlib import Path

import numpy as np

from .tracks import TrackTable, check_monotonic, column_index, load_numeric, read_header

COLUMNS = ["vehicle_id", "t_s", "x_m", "y_m"]
OPTIONAL = ["lane", "heading_rad"]


def read_track_csv(path: Path) -> TrackTable:
    path = Path(path)
    header = read_header(path, ",")
    lower = [h.lower() for h in header]
    extra = [c for c in OPTIONAL if c in lower]
    idx = column_index(path, header, COLUMNS + extra)
    d = load_numeric(path, idx, ",", 1)
    col = {c: d[:, len(COLUMNS) + i] for i, c in enumerate(extra)}
    if "recording" in lower:
        ri = lower.index("recording")
        with open(path, newline="") as f:
            r = csv.reader(f)
            next(r)
            rec = np.array([row[ri] for row in r])
    else:
        rec = np.full(d.shape[0], path.stem)
    vid = d[:, 0].astype(np.int64)
    check_monotonic(path, vid, d[:, 1])
    lane = col["lane"].astype(np.int64) if "lane" in col else np.full(vid.shape[0], -1, np.int64)
    return TrackTable(recording=rec, vehicle_id=vid, t_s=d[:, 1], x_m=d[:, 2], y_m=d[:, 3],
                      lane=lane, heading_rad=col.get("heading_rad"))


def write_track_csv(path: Path, t: TrackTable) -> None:
    from c2ftp.io import atomic_write_bytes
    head = t.heading_rad is not None
    lines = ["recording,vehicle_id,t_s,x_m,y_m,lane" + (",heading_rad" if head else "")]
    for i, (r, v, ts, x, y, ln) in enumerate(zip(t.recording, t.vehicle_id, t.t_s, t.x_m, t.y_m, t.lane)):
        lines.append(f"{r},{v},{ts:.1f},{x:.4f},{y:.4f},{ln}" + (f",{t.heading_rad[i]:.6f}" if head else ""))
    atomic_write_bytes(Path(path), ("\n".join(lines) + "\n").encode())
