"""The bundle manifest: one versioned JSON beside the three graphs (DESIGN.md §6)."""
from __future__ import annotations

import hashlib
import json
import re
from pathlib import Path

from .errors import BundleError

# 1.1: neighbours enter the coarse and context graphs as slots (slot_nbrs, slot_cell,
# slot_mask) and the manifest names the estimator kind; 1.0 bundles (dense 39-cell inputs)
# still load.
# 1.2: target frames from the lane direction or the target's own motion (docs/FRAMES.md);
# the feature spec adds lane_width_m, heading_window_s, min_motion_m, max_heading_diff_deg
# (older bundles get their defaults).
# 1.3: sampling.noise ("independent" or "latin_hypercube"; older bundles: independent).
FORMAT_VERSION = "1.3"
MANIFEST_FILE = "manifest.json"
GRAPH_FILES = {"coarse": "coarse.onnx", "context": "context.onnx", "estimator": "estimator.onnx"}
REQUIRED_KEYS = ("format_version", "preset", "graphs", "feature_spec", "diffusion", "scale", "units")


def sha256_file(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def check_version(found: str, expected: str = FORMAT_VERSION) -> None:
    if not isinstance(found, str) or not re.fullmatch(r"\d+\.\d+", found):
        raise BundleError(f"manifest format_version {found!r} is not 'major.minor' text; "
                          f"this runtime reads {expected}")
    f_major = int(found.split(".")[0])
    if f_major != int(expected.split(".")[0]):
        raise BundleError(f"bundle format version {found} is not compatible with this runtime's "
                          f"format version {expected} (major versions differ)")


def graph_path(bundle_dir: Path, name, role: str) -> Path:
    """The graph file ``name`` of a manifest as a path confined to the bundle directory: a
    plain relative file name, no '..', no absolute path, no symlink leading out."""
    if not isinstance(name, str) or not name:
        raise BundleError(f"graph {role!r}: file {name!r}; expected a file name inside the bundle")
    rel = Path(name)
    if rel.is_absolute() or ".." in rel.parts:
        raise BundleError(f"graph {role!r}: file {name!r} leaves the bundle directory; expected a "
                          "relative name inside it")
    p = bundle_dir / rel
    root = bundle_dir.resolve()
    if p.is_symlink() or root not in p.resolve().parents:
        raise BundleError(f"graph {role!r}: file {name!r} is a symlink or resolves outside "
                          f"{bundle_dir}; expected a plain file inside the bundle")
    return p


def load_manifest(bundle_dir, verify_hashes: bool = True) -> dict:
    """Read and validate ``bundle_dir/manifest.json``: version, keys, graph files, sha256."""
    bundle_dir = Path(bundle_dir)
    mpath = bundle_dir / MANIFEST_FILE
    if not mpath.is_file():
        raise BundleError(f"{mpath}: not found; expected a bundle directory written by `c2ftp export`")
    try:
        m = json.loads(mpath.read_text())
    except json.JSONDecodeError as e:
        raise BundleError(f"{mpath}: not valid JSON: {e}") from e
    missing = [k for k in REQUIRED_KEYS if k not in m]
    if missing:
        raise BundleError(f"{mpath}: missing keys {missing}; expected {list(REQUIRED_KEYS)}")
    check_version(m["format_version"])
    for role, fname in GRAPH_FILES.items():
        g = m["graphs"].get(role)
        if g is None:
            raise BundleError(f"{mpath}: no graph entry {role!r}; expected {sorted(GRAPH_FILES)}")
        p = graph_path(bundle_dir, g.get("file"), role)
        if not p.is_file():
            raise BundleError(f"{p}: graph {role!r} missing from the bundle")
        if verify_hashes:
            h = sha256_file(p)
            if h != g["sha256"]:
                raise BundleError(f"{p}: sha256 does not match the manifest's (file {h}, manifest {g['sha256']})")
    return m
