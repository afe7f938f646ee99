"""Embedded defaults: a public-domain NGSIM sample, and the shipped edge bundle (which lives in
c2ftp-runtime, ``c2ftp_runtime.default_bundle()``)."""
from __future__ import annotations

from pathlib import Path

from c2ftp_runtime import DEFAULT_BUNDLE, default_bundle

HERE = Path(__file__).resolve().parent
SAMPLE_CSV = HERE / "ngsim_us101_sample.csv"
BUNDLE_DIR = DEFAULT_BUNDLE  # ships with c2ftp-runtime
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
    return default_bundle()
