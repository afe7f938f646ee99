"""A bundle's manifest rewritten in place or into a copy, its graphs untouched: the one way
`c2ftp calibrate` (new sampling settings) and `benchmarks/step_study.py --attach` (a step study
in the metrics) change a bundle. Torch-free: numpy, onnxruntime's runtime package only."""
from __future__ import annotations

import dataclasses
import shutil
from pathlib import Path

from c2ftp_runtime.errors import InputError
from c2ftp_runtime.io import atomic_dir, atomic_write_bytes, atomic_write_json
from c2ftp_runtime.manifest import MANIFEST_FILE, Manifest, load_manifest

from .model_card import model_card

CARD_FILE = "MODEL_CARD.md"


def rewrite_manifest(src, out, new: Manifest) -> Manifest:
    """``src``'s files into ``out`` (the same directory or another) with ``new`` as the manifest and
    the model card rewritten from it where ``src`` has one, atomically; read back checked (hashes,
    schedules)."""
    new.check(str(Path(out) / MANIFEST_FILE))
    with atomic_dir(Path(out)) as tmp:
        for f in Path(src).iterdir():
            if f.is_file() and f.name != MANIFEST_FILE:
                shutil.copy2(f, tmp / f.name)
        atomic_write_json(tmp / MANIFEST_FILE, new.to_json())
        if (tmp / CARD_FILE).exists():
            atomic_write_bytes(tmp / CARD_FILE, model_card(new.to_json()).encode())
    return load_manifest(out)


def attach_metrics(bundle_dir, extra: dict) -> Manifest:
    """Merge {split: {key: value}} (e.g. a step study) into a bundle's manifest metrics and
    rewrite its model card, in place (rewrite_manifest). A split the manifest has no metrics
    for is refused, naming those it has."""
    b = Path(bundle_dir)
    m = load_manifest(b)
    missing = sorted(set(extra) - set(m.metrics))
    if missing:
        raise InputError(f"{b}: no metrics for splits {missing}; expected some of {sorted(m.metrics)}")
    return rewrite_manifest(b, b, dataclasses.replace(m, metrics={k: {**v, **extra.get(k, {})}
                                                                  for k, v in m.metrics.items()}))
