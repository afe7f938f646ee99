"""Which implementation does the work around the graphs: the native C++ core when it was
built (``pip install .`` compiles it), else numpy. Both give the same numbers (tests).

Set ``C2FTP_BACKEND=numpy`` to force the numpy path.

The built core records the sha256 of the C++ sources it was compiled from;
``native_stale()`` says when the sources on disk differ (rebuild: ``make native``).
"""
from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from . import _sources
from . import featurize as _np_feat
from . import frames as _frames
from . import philox as _np_philox
from . import sampling_numpy as _np_sampling
from . import scheduler as _np_scheduler
from . import slots as _np_slots
from .errors import InputError

_native = None
if os.environ.get("C2FTP_BACKEND", "").lower() != "numpy":
    try:
        from . import _native  # type: ignore[attr-defined,no-redef]
    except ImportError:
        _native = None


def backend() -> str:
    """'native' or 'numpy'."""
    return "native" if _native is not None else "numpy"


NATIVE_SOURCES = Path(__file__).resolve().parent / "native"
REBUILD = "rebuild it: `make native` (or `pip install -e runtime/ --no-build-isolation`)"


def sources_sha256(native_dir: Path = NATIVE_SOURCES) -> str | None:
    """sha256 of the C++ sources on disk (_sources.py, the function setup.py compiles in),
    None when they are not on disk."""
    return _sources.sources_sha256(native_dir)


def built_sha256() -> str | None:
    """The sources' sha256 the loaded native core was compiled from ('' for a core built
    before it recorded one); None when the numpy path is in use."""
    if _native is None:
        return None
    f = getattr(_native, "sources_sha256", None)
    return f() if f is not None else ""


def native_stale() -> str | None:
    """Why the loaded native core does not match the C++ sources on disk, or None (it
    matches, no native core is loaded, or the sources are absent)."""
    built, on_disk = built_sha256(), sources_sha256()
    if built is None or on_disk is None or built == on_disk:
        return None
    where = getattr(_native, "__file__", "c2ftp_runtime._native")
    if not built:
        return f"the native core {where} records no source hash (built before it did, or not by setup.py); {REBUILD}"
    return (f"the native core {where} was built from other sources (sha256 {built[:12]}...) than those in "
            f"{NATIVE_SOURCES} ({on_disk[:12]}...); {REBUILD}")


def backend_info() -> dict:
    """{"backend": 'native' | 'numpy', "stale": whether the loaded native core was built from
    sources other than those on disk, "sources_sha256": of the sources on disk (None: absent),
    "built_sha256": the loaded core's (None: numpy)}."""
    return {"backend": backend(), "stale": native_stale() is not None,
            "sources_sha256": sources_sha256(), "built_sha256": built_sha256()}


def target_normal(seed: int, first_target: int, n_targets: int, per_target: int, stream: int = 0) -> np.ndarray:
    """[n_targets, per_target] normals of targets first_target.. (philox.target_normal)."""
    if _native is None:
        return _np_philox.target_normal(seed, first_target, n_targets, per_target, stream)
    return _native.target_normal(int(seed), int(stream), int(first_target), int(n_targets), int(per_target))


def sample_bivariate(gauss: np.ndarray, z: np.ndarray) -> np.ndarray:
    if _native is None:
        return _np_sampling.sample_bivariate(gauss, z)
    return _native.sample_bivariate(gauss, z)


def sample_modes(probs: np.ndarray, k: int, placement: str) -> np.ndarray:
    """sampling.sample_modes; the native core computes "by_probability"."""
    if _native is None or placement != "by_probability":
        return _np_sampling.sample_modes(probs, k, placement)
    return _native.sample_modes_by_probability(np.ascontiguousarray(probs, dtype=np.float32), int(k))


def latin_hypercube(z: np.ndarray, modes: np.ndarray) -> np.ndarray:
    """sampling.latin_hypercube."""
    if _native is None:
        return _np_sampling.latin_hypercube(z, modes)
    return _native.latin_hypercube(np.ascontiguousarray(z, dtype=np.float32),
                                   np.ascontiguousarray(modes, dtype=np.int64))


def reverse_step(y: np.ndarray, eps: np.ndarray, a, b, c, noise=None) -> None:
    """In place: y <- a*y - b*eps (+ c*noise), float32 (scheduler.py (5))."""
    if _native is None:
        _np_scheduler.reverse_update(y, eps, a, b, c, noise, out=y)
        return
    if y.dtype != np.float32 or not y.flags.c_contiguous or not y.flags.writeable:
        raise InputError("reverse_step: y must be a writeable C-contiguous float32 array (updated in place)")
    _native.reverse_step(y, eps, float(a), float(b), float(c), noise)


def dense_to_slots(nbrs: np.ndarray, nbrs_mask: np.ndarray):
    """The packed neighbour slots of slots.py (the same arrays from either implementation)."""
    if _native is None:
        return _np_slots.dense_to_slots(nbrs, nbrs_mask)
    out, cell, mask = _native.pack_slots(nbrs, nbrs_mask)
    return _np_slots.Slots(nbrs=out, cell=cell, mask=mask)


def featurize_scene(vehicle_id, t_s, x_m, y_m, lane=None, spec=_np_feat.DEFAULT_SPEC, tol_s: float = 1e-3,
                    heading_rad=None):
    """(vehicle_ids [A], SceneFeatures) of every vehicle with a full history at the latest time."""
    if _native is None:
        return _np_feat.featurize_scene(vehicle_id, t_s, x_m, y_m, lane, spec, tol_s, heading_rad)
    n = np.asarray(vehicle_id).shape[0] if np.asarray(vehicle_id).ndim == 1 else 0
    lane = np.full(n, -1, np.int64) if lane is None else np.asarray(lane, np.int64)
    heading = np.full(n, np.nan) if heading_rad is None else np.asarray(heading_rad, np.float64)
    _np_feat.check_headings(heading)
    fx, fy = _frames.forward_from_heading(heading)
    try:
        ids, hist, nbrs, mask, origin, forward = _native.featurize_scene(
            np.asarray(vehicle_id, np.int64), np.asarray(t_s, np.float64), np.asarray(x_m, np.float64),
            np.asarray(y_m, np.float64), lane, np.atleast_1d(fx), np.atleast_1d(fy), spec.dt_s,
            spec.num_hist_steps, spec.grid_rows, spec.grid_cols, spec.cell_m, spec.lane_width_m,
            spec.heading_window_steps, spec.min_motion_m, spec.min_heading_cos,
            spec.lane_mismatch_m, tol_s)
    except ValueError as e:
        raise InputError(str(e)) from None
    return ids, _np_feat.SceneFeatures(hist=hist, nbrs=nbrs, nbrs_mask=mask, origin_xy=origin, forward_xy=forward)
