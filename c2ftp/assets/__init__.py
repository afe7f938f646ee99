"""Embedded defaults: the shipped edge bundle and a public-domain NGSIM sample."""
from __future__ import annotations

from pathlib import Path

HERE = Path(__file__).resolve().parent
SAMPLE_CSV = HERE / "ngsim_us101_sample.csv"
BUNDLE_DIR = HERE / "c2ftp-edge"
# the trained edge run (torch checkpoints) the bundle was exported from; repository only
RUN_DIR = HERE.parents[1] / "models" / "edge"


def sample_tracks():
    from c2ftp.data.track_csv import read_track_csv
    return read_track_csv(SAMPLE_CSV)


def sample_samples():
    """Samples of the embedded sample (all its vehicles), built by the data pipeline."""
    from c2ftp.data.samples import build_samples
    return build_samples(sample_tracks())


def bundle_dir() -> Path:
    if not (BUNDLE_DIR / "manifest.json").exists():
        raise FileNotFoundError(f"{BUNDLE_DIR}: the shipped edge bundle is missing from this install")
    return BUNDLE_DIR
