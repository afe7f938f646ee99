"""Embedded defaults: a public-domain NGSIM sample, and the shipped edge bundle (which lives in
c2ftp-runtime, ``c2ftp_runtime.default_bundle()``)."""
from __future__ import annotations

from pathlib import Path

from c2ftp_runtime import DEFAULT_BUNDLE, default_bundle

HERE = Path(__file__).resolve().parent
SAMPLE_CSV = HERE / "ngsim_us101_sample.csv"
BUNDLE_DIR = DEFAULT_BUNDLE  # ships with c2ftp-runtime
# the trained edge run (torch checkpoints) the bundle was exported from: in a checkout only
# (models/edge), never inside an installed package
REPO_RUN_DIR = HERE.parents[1] / "models" / "edge"


def run_dir() -> Path:
    """The shipped run's torch checkpoints: the checkout's models/edge. An installed (non-editable)
    package has none, and a command that needs them says to pass --checkpoint."""
    if not (REPO_RUN_DIR / "joint.pt").is_file():
        from c2ftp.config import ConfigError
        raise ConfigError(f"the shipped run's checkpoints are not at {REPO_RUN_DIR} (they live in a checkout of "
                          "the repository, not in an installed package): pass --checkpoint RUN_DIR")
    return REPO_RUN_DIR


def sample_tracks():
    from c2ftp.data.track_csv import read_track_csv
    return read_track_csv(SAMPLE_CSV)


def sample_samples():
    """Samples of the embedded sample (all its vehicles), built by the data pipeline."""
    from c2ftp.data.samples import build_samples
    return build_samples(sample_tracks())


def bundle_dir() -> Path:
    return default_bundle()
