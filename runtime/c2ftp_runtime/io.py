"""Files in and out of the runtime: atomic writes (nothing half-written survives a failure or
an interrupt), the plain track CSV that ``c2ftp-runtime predict`` reads, and the prediction
files it writes."""
from __future__ import annotations

import csv
import io
import json
import os
import shutil
import tempfile
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .errors import InputError


@contextmanager
def atomic_dir(out: Path):
    """Yield a temporary directory beside ``out``; on success move its files into ``out``.

    On any exception the temporary directory is removed and ``out`` is left as it was.
    """
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{out.name}.tmp-", dir=out.parent))
    try:
        yield tmp
        out.mkdir(parents=True, exist_ok=True)
        for p in sorted(tmp.rglob("*")):
            if p.is_file():
                dst = out / p.relative_to(tmp)
                dst.parent.mkdir(parents=True, exist_ok=True)
                os.replace(p, dst)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def atomic_write_bytes(path: Path, data: bytes) -> None:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)  # mkstemp makes 0600; give the usual file mode
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def atomic_write_json(path: Path, obj) -> None:
    atomic_write_bytes(path, (json.dumps(obj, indent=2) + "\n").encode())


# The track CSV: header ``vehicle_id,t_s,x_m,y_m`` + optional ``lane`` (ids ascending to the
# right of travel, < 0: none), ``heading_rad`` (direction of travel, radians counter-clockwise
# from +x, e.g. the lane direction from a map; empty or NaN: none) and ``recording`` (text).
# Metres and seconds in any planar frame; column names are case-insensitive, any order.
TRACK_COLUMNS = ("vehicle_id", "t_s", "x_m", "y_m")
TRACK_OPTIONAL = ("lane", "heading_rad")


@dataclass
class Tracks:
    """Rows of a track CSV, columns of equal length [N]."""
    vehicle_id: np.ndarray  # int64
    t_s: np.ndarray  # float64, s
    x_m: np.ndarray  # float64, m
    y_m: np.ndarray  # float64, m
    lane: np.ndarray  # int64, -1: none
    heading_rad: np.ndarray | None  # float64, NaN: none; None: no such column
    recording: np.ndarray  # str


def read_tracks_csv(path) -> Tracks:
    """A track CSV -> Tracks; InputError naming the file, line and column of the first bad value."""
    path = Path(path)
    try:
        with open(path, newline="", encoding="utf-8-sig") as f:
            rows = list(csv.reader(f))
    except OSError as e:
        raise InputError(f"{path}: cannot read: {e.strerror or e}") from None
    except UnicodeDecodeError as e:
        raise InputError(f"{path}: not a text file ({e.reason})") from None
    if not rows or not any(c.strip() for c in rows[0]):
        raise InputError(f"{path}: empty file: expected a header {','.join(TRACK_COLUMNS)}[,lane][,heading_rad] and rows")
    header = [c.strip().lower() for c in rows[0]]
    missing = [c for c in TRACK_COLUMNS if c not in header]
    if missing:
        raise InputError(f"{path}: missing column(s) {missing}; found {rows[0]}; expected "
                         f"{list(TRACK_COLUMNS)} + optional {list(TRACK_OPTIONAL) + ['recording']}")
    data = [r for r in rows[1:] if any(c.strip() for c in r)]
    if not data:
        raise InputError(f"{path}: no data rows: expected at least one after the header")
    cols = {}
    for name in TRACK_COLUMNS + TRACK_OPTIONAL:
        if name not in header:
            continue
        j = header.index(name)
        vals = np.empty(len(data), dtype=np.float64)
        for i, r in enumerate(data):
            text = r[j].strip() if j < len(r) else ""
            if text == "" and name == "heading_rad":
                vals[i] = np.nan
                continue
            try:
                vals[i] = float(text)
            except ValueError:
                raise InputError(f"{path}: line {i + 2}: column {name} = {text!r}; expected a number") from None
        cols[name] = vals
    for name in ("vehicle_id", "lane"):
        if name in cols:
            v = cols[name]
            bad = np.flatnonzero(~np.isfinite(v) | (v != np.round(v)))
            if bad.size:
                raise InputError(f"{path}: line {int(bad[0]) + 2}: {name} = {float(v[bad[0]])!r}; expected an integer")
    n = len(data)
    if "recording" in header:
        j = header.index("recording")
        rec = np.array([r[j].strip() if j < len(r) else "" for r in data])
    else:
        rec = np.full(n, path.stem)
    return Tracks(vehicle_id=cols["vehicle_id"].astype(np.int64), t_s=cols["t_s"], x_m=cols["x_m"], y_m=cols["y_m"],
                  lane=cols["lane"].astype(np.int64) if "lane" in cols else np.full(n, -1, np.int64),
                  heading_rad=cols.get("heading_rad"), recording=rec)


PREDICTION_FORMATS = ("npz", "json", "csv")


def sources(out) -> dict:
    """Where each target's K samples came from, as counts of its last ones [B] (the model's are the
    rest): ``kinematic_samples`` (turns.py, sideways.py) and ``lane_path_samples`` (lane_paths.py);
    0 where the Prediction does not say."""
    b = out.trajectories.shape[0]
    return {name: (np.zeros(b, np.int64) if v is None else np.asarray(v, np.int64))
            for name, v in (("kinematic_samples", getattr(out, "kinematic", None)),
                            ("lane_path_samples", getattr(out, "lane_path_samples", None)))}


def write_prediction(path: Path, fmt: str, out, extra: dict, dt_s: float) -> None:
    """npz: every array; json: one object per target; csv: one row per (target, sample, step);
    npz and json also say how many of each target's samples are kinematic or along lane paths.
    ``out``: a Prediction; ``extra``: vehicle_id / origin_xy / forward_xy / trajectories_xy of
    predict_tracks. Written atomically."""
    if fmt not in PREDICTION_FORMATS:
        raise InputError(f"format {fmt!r}; expected one of {list(PREDICTION_FORMATS)}")
    b, k, tf, _ = out.trajectories.shape
    ids = extra.get("vehicle_id", np.arange(b))
    if fmt == "npz":
        buf = io.BytesIO()
        np.savez(buf, trajectories=out.trajectories, mode_probs=out.mode_probs, coarse=out.coarse,
                 mode=out.mode, **sources(out), **extra)
        data = buf.getvalue()
    elif fmt == "json":
        targets = []
        src = sources(out)
        for i in range(b):
            t = {"target": int(ids[i]) if "vehicle_id" in extra else i, "mode": int(out.mode[i]),
                 "mode_probs": [round(float(v), 6) for v in out.mode_probs[i]],
                 **{k: int(v[i]) for k, v in src.items()},
                 "trajectories_m": np.round(out.trajectories[i].astype(np.float64), 4).tolist()}
            if "origin_xy" in extra:
                t["origin_xy_m"] = [float(v) for v in extra["origin_xy"][i]]
                t["forward_xy"] = [float(v) for v in extra["forward_xy"][i]]
                t["trajectories_xy_m"] = np.round(extra["trajectories_xy"][i], 4).tolist()
            targets.append(t)
        data = json.dumps({"frame": "trajectories_m: target frame (x right of travel, y along travel, "
                                    "origin at the target now), metres; trajectories_xy_m: the input's frame",
                           "dt_s": dt_s, "shape": "[targets][K][25 steps][x, y]", "targets": targets}).encode()
    else:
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
    atomic_write_bytes(path, data)
