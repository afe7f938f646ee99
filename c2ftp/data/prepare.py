"""``c2ftp prepare``: source files -> train/val/test (or all) .npz + summary.json."""
from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from c2ftp.io import atomic_dir, atomic_write_json
from c2ftp.progress import progress
from c2ftp_runtime.manifest import sha256_file as sha256

from .commonroad import PATTERNS as COMMONROAD_PATTERNS
from .commonroad import read_commonroad
from .highd import read_highd
from .interaction import PATTERNS as INTERACTION_PATTERNS
from .interaction import read_interaction
from .ngsim import read_ngsim
from .ngsim_metric import read_ngsim_metric
from .paths import expand_files
from .samples import LAT_NAMES, LON_NAMES, SampleSet, build_samples, split_masks
from .tracks import DataFormatError, TrackTable

READERS = {"ngsim": (read_ngsim, ("*.txt", "*.csv")),
           "ngsim-metric": (read_ngsim_metric, ("*.csv",)),
           "commonroad": (read_commonroad, COMMONROAD_PATTERNS),
           "highd": (read_highd, ("*_tracks.csv",)),
           "interaction": (read_interaction, INTERACTION_PATTERNS)}
SPLIT_BY = {"ngsim": "vehicle", "ngsim-metric": "vehicle", "commonroad": "recording",
            "highd": "vehicle", "interaction": "recording"}


def expand_paths(source: str, paths) -> list[Path]:
    """Files as given; directories expand to their files of the source's pattern."""
    if source not in READERS:
        raise DataFormatError(f"unknown source {source!r}; expected one of {sorted(READERS)}")
    return expand_files(source, READERS[source][1], paths)


def read_tracks(source: str, paths, show_progress: bool = True) -> TrackTable:
    files = expand_paths(source, paths)
    reader = READERS[source][0]
    tables = []
    with progress(total=len(files), desc=f"read {source}", disable=not show_progress) as bar:
        for f in files:
            tables.append(reader(f))
            bar.update(1)
    return TrackTable.concat(tables)


def describe(s: SampleSet) -> dict:
    return {"samples": len(s),
            "lat": {n: int(np.sum(s.lat == i)) for i, n in enumerate(LAT_NAMES)},
            "lon": {n: int(np.sum(s.lon == i)) for i, n in enumerate(LON_NAMES)},
            "mean_neighbours": float(s.nbrs_mask.sum(1).mean()) if len(s) else 0.0,
            "recordings": int(np.unique(s.recording).size),
            "vehicles": int(np.unique(np.char.add(s.recording.astype(str),
                                                  s.vehicle_id.astype(str))).size)}


def prepare(source: str, paths, out: Path, split: str = "by-vehicle",
            show_progress: bool = True) -> dict:
    if split not in ("by-vehicle", "all"):
        raise DataFormatError(f"--split {split!r}; expected 'by-vehicle' or 'all'")
    t0 = time.perf_counter()
    files = expand_paths(source, paths)
    tracks = read_tracks(source, files, show_progress)
    recs = np.unique(tracks.recording)
    with progress(total=len(recs), desc="build samples", disable=not show_progress) as bar:
        samples = build_samples(tracks, progress=bar.update)
    if len(samples) == 0:
        raise DataFormatError("no samples: no vehicle has 3 s of history and 5 s of future")
    if split == "all":
        parts = {"all": samples}
    else:
        masks = split_masks(samples, SPLIT_BY[source])
        parts = {k: samples.subset(m) for k, m in masks.items()}
    summary = {"source": source, "split": split if split == "all" else f"by-{SPLIT_BY[source]}",
               "track_rows": len(tracks), "splits": {k: describe(v) for k, v in parts.items()},
               "files": [{"path": str(f), "sha256": sha256(f)} for f in files],
               "seconds": None}
    with atomic_dir(Path(out)) as tmp:
        for name, part in parts.items():
            np.savez(tmp / f"{name}.npz", **part.arrays())
        summary["seconds"] = round(time.perf_counter() - t0, 3)
        atomic_write_json(tmp / "summary.json", summary)
    return summary
