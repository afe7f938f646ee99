"""INTERACTION dataset track files (``recorded_trackfiles/<scene>/vehicle_tracks_XXX.csv``).

Columns (the dataset's format description): track_id, frame_id, timestamp_ms, agent_type, x, y,
vx, vy, psi_rad, length, width; 10 Hz; x, y in metres in the scene's map frame (the scene's
Lanelet2 map, ``.osm_xy``, shares it: ``c2ftp.data.lanelet2``). The rule:

1. Every row of a vehicle file is a vehicle (cars and trucks; people and bicycles are in the
   ``pedestrian_tracks_*`` files, not read).
2. recording = ``<scene folder>/<file stem>`` (a file's track ids restart at 1).
3. t_s = timestamp_ms / 1000; heading_rad = psi_rad (the tracker's heading: the target frame's
   direction where it is given, docs/FRAMES.md); no lane ids (lane -1); length and width kept.
4. Within a track, times must strictly increase (check_monotonic names the line).
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from .tracks import DataFormatError, TrackTable, check_monotonic, column_index, load_numeric, read_header

COLUMNS = ["track_id", "timestamp_ms", "x", "y", "psi_rad", "length", "width"]
PATTERNS = ("vehicle_tracks_*.csv", "*/vehicle_tracks_*.csv")


def read_interaction(path) -> TrackTable:
    path = Path(path)
    header = read_header(path)
    d = load_numeric(path, column_index(path, header, COLUMNS), ",", 1)
    if not np.all(np.isfinite(d[:, :5])):
        (i,) = np.argwhere(~np.isfinite(d[:, :5]).all(1))[0]
        raise DataFormatError(f"{path}: line {int(i) + 2}: a non-finite track_id, time, position or psi_rad; "
                              "expected numbers")
    vid, t_s = d[:, 0].astype(np.int64), d[:, 1] / 1000.0
    check_monotonic(path, vid, t_s)
    n = vid.shape[0]
    return TrackTable(recording=np.full(n, f"{path.parent.name}/{path.stem}"), vehicle_id=vid, t_s=t_s,
                      x_m=d[:, 2], y_m=d[:, 3], lane=np.full(n, -1, np.int64), length_m=d[:, 5], width_m=d[:, 6],
                      heading_rad=d[:, 4])
