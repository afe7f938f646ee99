"""``c2ftp export --checkpoint RUN_DIR --out BUNDLE_DIR [--check] [--metrics JSON...]``."""
from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from c2ftp.io import atomic_dir, atomic_write_json

from .bundle import export_bundle
from .parity import format_report, parity

PARITY_TOL_M = 1e-4


def _metrics(arg):
    if not arg:
        return None
    out = {}
    for item in arg.split(","):
        name, _, path = item.partition("=")
        if not path:
            name, path = Path(name).stem, name
        out[name] = json.loads(Path(path).read_text())
    return out


def parity_inputs(data: str | None, n: int = 64, seed: int = 0):
    """Seeded real samples from a prepared .npz, else the embedded NGSIM sample's scene."""
    if data:
        from c2ftp_runtime.cli import load_samples
        hist, nbrs, mask = load_samples(Path(data))  # InputError naming the file when it is not one
        idx = np.random.default_rng(seed).choice(hist.shape[0], min(n, hist.shape[0]), replace=False)
        idx.sort()
        return hist[idx], nbrs[idx], mask[idx]
    from c2ftp.assets import sample_samples
    s = sample_samples()
    idx = np.random.default_rng(seed).choice(len(s), min(n, len(s)), replace=False)
    idx.sort()
    return s.hist[idx], s.nbrs[idx], s.nbrs_mask[idx]


def run_export(a) -> None:
    inputs = parity_inputs(a.data) if a.check else None  # a bad --data file refused before anything is written
    # with --check the bundle is written to a directory beside --out and moved there only once
    # its parity holds: a bundle that failed the check never replaces --out
    with atomic_dir(Path(a.out)) as tmp:
        m = export_bundle(Path(a.checkpoint), tmp, metrics=_metrics(a.metrics),
                          placement=getattr(a, "placement", None) or "top_mode",
                          roads=getattr(a, "roads", None) or "highway",
                          noise=getattr(a, "noise", None) or "independent")
        size = sum(g["bytes"] for g in m.graphs.values())
        if a.check:
            rep = parity(Path(a.checkpoint), tmp, *inputs)
            print(format_report(rep))
            atomic_write_json(tmp / "parity.json", rep)
            nonfinite = [n for n, r in rep.get("graphs", {}).items() if not math.isfinite(r["max_abs"])]
            if nonfinite:
                raise SystemExit(f"parity failed: {', '.join(nonfinite)} not finite (nan or inf in torch's or "
                                 f"onnxruntime's outputs; expected finite numbers); {a.out} not written")
            if not rep["max_abs_loop_m"] <= PARITY_TOL_M:  # nan fails too
                raise SystemExit(f"parity failed: max abs error over the loop {rep['max_abs_loop_m']:.3e} m "
                                 f"> {PARITY_TOL_M} m; {a.out} not written")
    print(f"wrote {a.out}: 3 graphs, {size / 1e6:.2f} MB, preset {m.preset['name']}, format {m.format_version}")
    if a.check:
        print(f"parity ok: loop max abs {rep['max_abs_loop_m']:.3e} m <= {PARITY_TOL_M} m")
