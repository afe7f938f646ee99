"""highD readers: ``XX_tracks.csv`` + ``XX_tracksMeta.csv`` + ``XX_recordingMeta.csv``.

highD's x runs along the road image, y downward, bounding-box top-left corners, 25 Hz.
Direction 2 drives toward +x: y along travel = x, lateral = image y (driver's right),
laneId already ascends to the right. Direction 1 drives toward -x and is flipped: y = -x,
lateral = -image y, and its lane ids are mirrored so that they ascend to the right.
Each (recording, direction) is its own recording, so neighbours never cross the median.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from .tracks import (ALONG_Y_RAD, DataFormatError, TrackTable, check_monotonic, column_index,
                     load_numeric, read_header)

TRACK_COLUMNS = ["frame", "id", "x", "y", "width", "height", "laneId"]


def _companions(path: Path) -> tuple[Path, Path, str]:
    name = path.name
    if not name.endswith("_tracks.csv"):
        raise DataFormatError(f"{path}: expected a highD file named XX_tracks.csv")
    prefix = name[: -len("_tracks.csv")]
    meta = path.with_name(f"{prefix}_tracksMeta.csv")
    rec = path.with_name(f"{prefix}_recordingMeta.csv")
    for p in (meta, rec):
        if not p.exists():
            raise DataFormatError(f"{path}: companion file {p.name} not found beside it")
    return meta, rec, prefix


def read_highd(path: Path) -> TrackTable:
    path = Path(path)
    meta_p, rec_p, prefix = _companions(path)
    rh = read_header(rec_p)
    (fr_i,) = column_index(rec_p, rh, ["frameRate"])
    frame_rate = float(load_numeric(rec_p, [fr_i], ",", 1)[0, 0])
    if not frame_rate > 0:
        raise DataFormatError(f"{rec_p}: frameRate {frame_rate}; expected > 0")
    mh = read_header(meta_p)
    mi = column_index(meta_p, mh, ["id", "drivingDirection"])
    meta = load_numeric(meta_p, mi, ",", 1)
    direction = dict(zip(meta[:, 0].astype(np.int64), meta[:, 1].astype(np.int64)))

    th = read_header(path)
    ti = column_index(path, th, TRACK_COLUMNS)
    d = load_numeric(path, ti, ",", 1)
    frame, vid = d[:, 0].astype(np.int64), d[:, 1].astype(np.int64)
    t = frame / frame_rate
    check_monotonic(path, vid, t)
    unknown = np.setdiff1d(np.unique(vid), np.array(list(direction), dtype=np.int64))
    if unknown.size:
        raise DataFormatError(f"{path}: vehicle ids {unknown[:5].tolist()} have no row in "
                              f"{meta_p.name}")
    dirn = np.vectorize(direction.get, otypes=[np.int64])(vid)
    bad = ~np.isin(dirn, (1, 2))
    if bad.any():
        raise DataFormatError(f"{meta_p}: drivingDirection {dirn[bad][0]}; expected 1 or 2")
    cx = d[:, 2] + d[:, 4] / 2.0
    cy = d[:, 3] + d[:, 5] / 2.0
    lane_id = d[:, 6].astype(np.int64)
    up = dirn == 1
    y_m = np.where(up, -cx, cx)
    x_m = np.where(up, -cy, cy)
    lane = lane_id.copy()
    if up.any():
        lo, hi = lane_id[up].min(), lane_id[up].max()
        lane[up] = lo + hi - lane_id[up]
    rec = np.char.add(f"highd-{prefix}-dir", dirn.astype(str))
    return TrackTable(recording=rec, vehicle_id=vid, t_s=t, x_m=x_m, y_m=y_m, lane=lane,
                      length_m=d[:, 4], width_m=d[:, 5], heading_rad=np.full(vid.shape[0], ALONG_Y_RAD))
