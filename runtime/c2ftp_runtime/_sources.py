"""The sha256 of the native core's C++ sources: stdlib only, so that runtime/setup.py loads
this file by path at build time (before the package is importable) and the runtime compares
the built core against the sources with the very same function (backends.native_stale)."""
from __future__ import annotations

import hashlib
from pathlib import Path


def sources_sha256(native_dir: Path) -> str | None:
    """sha256 over the sorted *.cpp and *.hpp of ``native_dir`` (name, NUL, bytes, NUL each);
    None when there are none."""
    files = sorted([*Path(native_dir).glob("*.cpp"), *Path(native_dir).glob("*.hpp")], key=lambda p: p.name)
    if not files:
        return None
    h = hashlib.sha256()
    for p in files:
        h.update(p.name.encode() + b"\0" + p.read_bytes() + b"\0")
    return h.hexdigest()
