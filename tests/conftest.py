from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
SHARED = Path(os.environ.get("C2FTP_SHARED", ROOT.parent / "shared"))
METRIC_DIR = SHARED / "data" / "ngsim" / "chenshimao_us101_partial"
COMMONROAD_DIR = SHARED / "data" / "ngsim" / "commonroad_us101"


def need(path: Path):
    if not path.exists():
        pytest.skip(f"{path} is absent: the real NGSIM data lives in ../shared beside the repo")
    return path


@pytest.fixture(scope="session")
def metric_samples():
    from c2ftp.data.prepare import read_tracks
    from c2ftp.data.samples import build_samples
    files = sorted(need(METRIC_DIR).glob("*.csv"))[:60]
    return build_samples(read_tracks("ngsim-metric", files, show_progress=False))


@pytest.fixture(scope="session")
def tiny_bundle(tmp_path_factory):
    """An untrained edge bundle (random weights): for runtime mechanics, not accuracy."""
    pytest.importorskip("torch")
    from c2ftp.config import EDGE
    from c2ftp.training.checkpoint import save_untrained_run
    from c2ftp_export.bundle import export_bundle
    d = tmp_path_factory.mktemp("bundle")
    run = save_untrained_run(d / "run", EDGE, scale=(1.0, 15.0))
    export_bundle(run, d / "bundle")
    return run, d / "bundle"


def scene_inputs(n=3, seed=0, present=0.2):
    """n synthetic targets that pass the runtime's plausibility checks: a random-walk
    history ending at (0, 0) and, in each occupied cell, a smooth neighbour track that ends
    inside its cell (target frame, metres)."""
    rng = np.random.default_rng(seed)
    hist = np.cumsum(rng.normal(0, 1, (n, 16, 2)), axis=1).astype(np.float32)
    hist -= hist[:, -1:]
    cells = np.arange(39)
    dx = (cells // 13 - 1) * 3.7 + rng.normal(0, 0.3, (n, 39))
    dy = (cells % 13 - 6) * 4.572 + rng.uniform(-2.2, 2.2, (n, 39))
    v = rng.normal(0, 1.0, (n, 39, 1, 2))
    steps = (np.arange(16) - 15)[None, None, :, None] * 0.2
    nbrs = (np.stack([dx, dy], axis=-1)[:, :, None, :] + v * steps).astype(np.float32)
    mask = rng.random((n, 39)) < present
    mask[:, 19] = False  # the target's own cell stays empty, as the featurizer keeps it
    nbrs[~mask] = 0
    return hist, nbrs, mask
