"""Copies of the shipped bundle with a hand-edited manifest (runtime/tests and tests/)."""
from __future__ import annotations

import json
import shutil

from pathlib import Path

from c2ftp_runtime import DEFAULT_BUNDLE

SHIPPED = DEFAULT_BUNDLE
# the shipped graphs under bundle 1.6's manifest: the plain reverse loop (no refinement
# weights, no kinematic samples), for tests of the loop and the graphs themselves
PLAIN = Path(__file__).resolve().parent / "fixtures" / "c2ftp-edge-1.6"


def bundle_copy(tmp_path, name="b", src=PLAIN):
    """A copy to edit: by default of PLAIN (the shipped graphs, the plain loop)."""
    return shutil.copytree(src, tmp_path / name)


def edit_manifest(b, fn):
    m = json.loads((b / "manifest.json").read_text())
    fn(m)
    (b / "manifest.json").write_text(json.dumps(m))
