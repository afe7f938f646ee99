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


from c2ftp_runtime.synthetic import scene_inputs  # noqa: E402,F401  (re-exported for the tests)


@pytest.fixture()
def hide_import(monkeypatch):
    """hide_import("torch"): importing that module (or a submodule) raises ImportError for the
    rest of the test, as in an install without it."""
    import builtins
    real = builtins.__import__

    def hide(module: str):
        def fake(name, *a, **k):
            if name == module or name.startswith(module + "."):
                raise ImportError(f"no {module}")
            return real(name, *a, **k)
        monkeypatch.setattr(builtins, "__import__", fake)
    return hide
