"""Helpers shared by the lab's studies (nothing in the product imports ``lab``).

Run a study from the repository root as a module, e.g. ``python -m lab.recipe.study --help``.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from c2ftp.data.samples import SampleSet

# the validation splits every study scores on (``make data`` writes them)
DOMAINS = {"ngsim": "data/metric/val.npz", "commonroad": "data/commonroad/val.npz", "mona": "data/mona/val.npz"}


def val_subsets(n: int) -> dict:
    """{domain: at most n samples of its validation split}: a seeded random subset (seed 0), in
    order, the same for every run and every pilot script."""
    sets = {}
    for name, path in DOMAINS.items():
        s = SampleSet.load(path)
        keep = np.sort(np.random.default_rng(0).choice(len(s), n, replace=False)) if n < len(s) else np.arange(len(s))
        sets[name] = s.subset(keep)
    return sets


def run_with_denoiser(run: Path, fallback: Path, tmp: Path) -> Path:
    """A directory holding the run's coarse checkpoint and a denoiser (the run's own or the
    fallback's), so that load_run finds both."""
    if (run / "denoiser.pt").exists() or (run / "refine.pt").exists():
        return run
    d = tmp / run.name
    d.mkdir()
    for f in ("joint.pt", "coarse.pt"):
        if (run / f).exists():
            (d / f).symlink_to((run / f).resolve())
            break
    for f in ("refine.pt", "denoiser.pt"):
        if (fallback / f).exists():
            (d / f).symlink_to((fallback / f).resolve())
    return d
