"""The metric per-vehicle NGSIM US-101 CSVs (``chenshimao_us101_partial/<id>.csv``)."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from .tracks import ALONG_Y_RAD, TrackTable, check_monotonic, column_index, load_numeric, read_header

COLUMNS = ["Vehicle_ID", "Frame_ID", "Global_Time", "local_x(m)", "local_y(m)"]
LANE_WIDTH_M = 3.66  # 12 ft
FRAME_DT_S = 0.1


def lane_from_x(x_m: np.ndarray) -> np.ndarray:
    """lane = floor(local_x / 3.66) + 1 (SOURCES.md): 1-5 main lanes, 6 auxiliary."""
    return np.floor(x_m / LANE_WIDTH_M).astype(np.int64) + 1


def read_ngsim_metric(path: Path) -> TrackTable:
    path = Path(path)
    header = read_header(path, ",")
    idx = column_index(path, header, COLUMNS)
    d = load_numeric(path, idx, ",", 1)
    vid = d[:, 0].astype(np.int64)
    frame = d[:, 1].astype(np.int64)
    t = frame * FRAME_DT_S
    check_monotonic(path, vid, t)
    period = np.round(d[:, 2] - 100.0 * d[:, 1]).astype(np.int64)
    rec = np.char.add("us101@", period.astype(str))
    return TrackTable(recording=rec, vehicle_id=vid, t_s=t, x_m=d[:, 3], y_m=d[:, 4],
                      lane=lane_from_x(d[:, 3]), heading_rad=np.full(vid.shape[0], ALONG_Y_RAD))
