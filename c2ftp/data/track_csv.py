"""The project's own plain track CSV (what `c2ftp predict --input` reads and the embedded
sample uses): header ``vehicle_id,t_s,x_m,y_m,lane`` (+ optional ``recording``), metres,
seconds, x lateral, y along travel, lanes ascending to the right."""
from __future__ import annotations

import csv
from pathlib import Path

import numpy as np

from .tracks import TrackTable, check_monotonic, column_index, load_numeric, read_header

COLUMNS = ["vehicle_id", "t_s", "x_m", "y_m", "lane"]


def read_track_csv(path: Path) -> TrackTable:
    path = Path(path)
    header = read_header(path, ",")
    idx = column_index(path, header, COLUMNS)
    d = load_numeric(path, idx, ",", 1)
    lower = [h.lower() for h in header]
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
    return TrackTable(recording=rec, vehicle_id=vid, t_s=d[:, 1], x_m=d[:, 2], y_m=d[:, 3],
                      lane=d[:, 4].astype(np.int64))


def write_track_csv(path: Path, t: TrackTable) -> None:
    from c2ftp.io import atomic_write_bytes
    lines = ["recording,vehicle_id,t_s,x_m,y_m,lane"]
    for r, v, ts, x, y, ln in zip(t.recording, t.vehicle_id, t.t_s, t.x_m, t.y_m, t.lane):
        lines.append(f"{r},{v},{ts:.1f},{x:.4f},{y:.4f},{ln}")
    atomic_write_bytes(Path(path), ("\n".join(lines) + "\n").encode())
