"""Copies of the shipped bundle with a hand-edited manifest (runtime/tests and tests/)."""
from __future__ import annotations

import json
import shutil

from c2ftp_runtime import DEFAULT_BUNDLE

SHIPPED = DEFAULT_BUNDLE


def bundle_copy(tmp_path, name="b"):
    return shutil.copytree(SHIPPED, tmp_path / name)


def edit_manifest(b, fn):
    m = json.loads((b / "manifest.json").read_text())
    fn(m)
    (b / "manifest.json").write_text(json.dumps(m))
