"""The track table every reader produces: one row per (recording, vehicle, time)."""
from __future__ import annotations

import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from c2ftp_runtime.errors import C2FTPError

FEET_TO_M = 0.3048
ALONG_Y_RAD = float(np.pi / 2)  # heading of traffic driving along +y (road-frame readers)


class DataFormatError(C2FTPError, ValueError):
    """A source file does not match its format; the message names the file (and line)."""


@dataclass
class TrackTable:
    """Columns of equal length. Units: seconds, metres, radians; lanes ascend to the right.

    x/y are in any planar frame (the road-frame readers: x lateral, y along travel, with
    heading pi/2); ``heading_rad`` is each row's direction of travel from the map (radians
    counter-clockwise from +x, NaN: none), None when the source has no map.
    """

    recording: np.ndarray  # [N] str
    vehicle_id: np.ndarray  # [N] int64
    t_s: np.ndarray  # [N] float64
    x_m: np.ndarray  # [N] float64
    y_m: np.ndarray  # [N] float64
    lane: np.ndarray  # [N] int64, < 0: none
    length_m: np.ndarray | None = None
    width_m: np.ndarray | None = None
    heading_rad: np.ndarray | None = None

    def __len__(self) -> int:
        return int(self.vehicle_id.shape[0])

    @staticmethod
    def concat(tables: list["TrackTable"]) -> "TrackTable":
        if not tables:
            raise DataFormatError("no track tables to concatenate")
        def cat(name):
            cols = [getattr(t, name) for t in tables]
            if any(c is None for c in cols):
                return None
            return np.concatenate(cols)
        return TrackTable(**{k: cat(k) for k in
                             ("recording", "vehicle_id", "t_s", "x_m", "y_m", "lane",
                              "length_m", "width_m", "heading_rad")})


def check_monotonic(path: Path, vehicle_id: np.ndarray, t_s: np.ndarray,
                    line_offset: int = 2, recording: np.ndarray | None = None) -> None:
    """Within each vehicle (of each recording), in file order, times must strictly increase."""
    same = vehicle_id[1:] == vehicle_id[:-1]
    if recording is not None:
        same &= recording[1:] == recording[:-1]
    bad = np.flatnonzero(same & (t_s[1:] <= t_s[:-1]))
    if bad.size:
        i = int(bad[0]) + 1
        raise DataFormatError(
            f"{path}: line {i + line_offset}: vehicle {vehicle_id[i]} time {t_s[i]:.3f} s "
            f"does not increase after {t_s[i - 1]:.3f} s: expected strictly increasing "
            "frames within a vehicle")


def read_header(path: Path, sep: str | None = ",") -> list[str]:
    try:
        with open(path, "r", encoding="utf-8-sig") as f:
            line = f.readline()
    except OSError as e:
        raise DataFormatError(f"{path}: cannot read: {e.strerror or e}") from e
    except UnicodeDecodeError as e:
        raise DataFormatError(f"{path}: not a text file ({e.reason})") from e
    if not line.strip():
        raise DataFormatError(f"{path}: empty file: expected a header line and rows")
    return [c.strip() for c in (line.split(sep) if sep else line.split())]


def column_index(path: Path, header: list[str], wanted: list[str]) -> list[int]:
    """Case-insensitive column lookup; raises naming the missing columns."""
    lower = [h.lower() for h in header]
    missing = [w for w in wanted if w.lower() not in lower]
    if missing:
        raise DataFormatError(f"{path}: missing column(s) {missing}; found {header}")
    return [lower.index(w.lower()) for w in wanted]


def load_numeric(path: Path, usecols: list[int], delimiter: str | None, skiprows: int) -> np.ndarray:
    """np.loadtxt with errors that name the file and the line."""
    try:
        with warnings.catch_warnings():  # numpy warns of an empty file; the error below says it
            warnings.simplefilter("ignore", UserWarning)
            data = np.loadtxt(path, delimiter=delimiter, skiprows=skiprows, usecols=usecols,
                              dtype=np.float64, ndmin=2, encoding="utf-8-sig")
    except ValueError as e:
        raise DataFormatError(f"{path}: malformed row: {e} (row numbers count data rows "
                              f"after {skiprows} header line(s))") from e
    except OSError as e:
        raise DataFormatError(f"{path}: cannot read: {e}") from e
    if data.shape[0] == 0:
        raise DataFormatError(f"{path}: no data rows: expected at least one")
    return data
