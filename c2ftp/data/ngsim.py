"""NGSIM readers: the raw trajectory text (18 columns, feet) and the open-data CSV."""
from __future__ import annotations

import csv
from pathlib import Path

import numpy as np

from .tracks import (ALONG_Y_RAD, FEET_TO_M, DataFormatError, TrackTable, check_monotonic,
                     column_index, load_numeric, read_header)

RAW_COLUMNS = ["Vehicle_ID", "Frame_ID", "Total_Frames", "Global_Time", "Local_X", "Local_Y",
               "Global_X", "Global_Y", "v_Length", "v_Width", "v_Class", "v_Vel", "v_Acc",
               "Lane_ID", "Preceding", "Following", "Space_Headway", "Time_Headway"]
FRAME_DT_S = 0.1
_NEED = ["Vehicle_ID", "Frame_ID", "Global_Time", "Local_X", "Local_Y", "v_Length",
         "v_Width", "Lane_ID"]


def _period_key(global_time_ms: np.ndarray, frame: np.ndarray) -> np.ndarray:
    """Epoch ms of frame 0: constant within a recording period."""
    return np.round(global_time_ms - 100.0 * frame).astype(np.int64)


def _table(path, recording, cols: dict) -> TrackTable:
    vid = cols["Vehicle_ID"].astype(np.int64)
    frame = cols["Frame_ID"].astype(np.int64)
    t = frame * FRAME_DT_S
    check_monotonic(path, vid, t, recording=recording)
    return TrackTable(recording=recording, vehicle_id=vid, t_s=t,
                      x_m=cols["Local_X"] * FEET_TO_M, y_m=cols["Local_Y"] * FEET_TO_M,
                      lane=cols["Lane_ID"].astype(np.int64),
                      length_m=cols["v_Length"] * FEET_TO_M, width_m=cols["v_Width"] * FEET_TO_M,
                      heading_rad=np.full(vid.shape[0], ALONG_Y_RAD))


def read_ngsim_raw(path: Path) -> TrackTable:
    """``trajectories-*.txt``: whitespace separated, no header, 18 numeric columns."""
    path = Path(path)
    first = read_header(path, sep=None)
    if len(first) != len(RAW_COLUMNS):
        raise DataFormatError(f"{path}: line 1 has {len(first)} fields; expected the "
                              f"{len(RAW_COLUMNS)} NGSIM columns {RAW_COLUMNS}")
    try:
        [float(v) for v in first]
    except ValueError:
        raise DataFormatError(f"{path}: line 1 is not numeric: expected raw NGSIM rows "
                              "(for the CSV export with a header, the same --source reads it)") from None
    idx = [RAW_COLUMNS.index(c) for c in _NEED]
    data = load_numeric(path, idx, None, 0)
    cols = {c: data[:, i] for i, c in enumerate(_NEED)}
    key = _period_key(cols["Global_Time"], cols["Frame_ID"])
    rec = np.array([f"{path.stem}@{k}" for k in key]) if np.unique(key).size > 1 else \
        np.full(data.shape[0], path.stem)
    t = _table(path, rec, cols)
    return t


def read_ngsim_csv(path: Path) -> TrackTable:
    """Open-data CSV export: header line, same fields plus e.g. Location."""
    path = Path(path)
    header = read_header(path, ",")
    idx = column_index(path, header, _NEED)
    lower = [h.lower() for h in header]
    loc_i = lower.index("location") if "location" in lower else None
    data = load_numeric(path, idx, ",", 1)
    cols = {c: data[:, i] for i, c in enumerate(_NEED)}
    if loc_i is not None:
        with open(path, newline="", encoding="utf-8-sig") as f:
            reader = csv.reader(f)
            next(reader)
            loc = np.array([r[loc_i].strip() for r in reader])
    else:
        loc = np.full(data.shape[0], path.stem)
    key = _period_key(cols["Global_Time"], cols["Frame_ID"])
    rec = np.char.add(np.char.add(loc.astype(str), "@"), key.astype(str))
    # rows are sorted by vehicle then frame within one location/period only
    order = np.lexsort((cols["Frame_ID"], cols["Vehicle_ID"], rec))
    sorted_ok = np.all(order == np.arange(order.size))
    tab = _table(path, rec, cols) if sorted_ok else None
    if tab is None:
        # several locations interleaved: check monotonicity per recording in file order
        for r in np.unique(rec):
            m = rec == r
            check_monotonic(path, cols["Vehicle_ID"][m].astype(np.int64),
                            cols["Frame_ID"][m] * FRAME_DT_S)
        sub = {c: v[order] for c, v in cols.items()}
        tab = _table(path, rec[order], sub)
    return tab


def read_ngsim(path: Path) -> TrackTable:
    """Either NGSIM format, told apart by the first line."""
    path = Path(path)
    header = read_header(path, ",")
    if len(header) > 1 and any(h.lower() == "vehicle_id" for h in header):
        return read_ngsim_csv(path)
    return read_ngsim_raw(path)
