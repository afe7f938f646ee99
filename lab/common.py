"""Helpers shared by the lab's studies (nothing in the product imports ``lab``).

Run a study from the repository root as a module, e.g. ``python -m lab.recipe.study --help``.
"""
from __future__ import annotations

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
