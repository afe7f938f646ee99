"""Sample sets as torch tensors; batches as a dataclass."""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from .samples import SampleSet
from .tracks import DataFormatError


@dataclass
class Batch:
    hist: torch.Tensor  # [B, 16, 2]
    fut: torch.Tensor  # [B, 25, 2]
    nbrs: torch.Tensor  # [B, 39, 16, 2]
    nbrs_mask: torch.Tensor  # [B, 39] bool
    lat: torch.Tensor  # [B] int64
    lon: torch.Tensor  # [B] int64

    def __len__(self):
        return int(self.hist.shape[0])

    def index(self, idx) -> "Batch":
        return Batch(*(getattr(self, f)[idx] for f in ("hist", "fut", "nbrs", "nbrs_mask", "lat", "lon")))

    def to(self, device) -> "Batch":
        return Batch(*(getattr(self, f).to(device) for f in ("hist", "fut", "nbrs", "nbrs_mask", "lat", "lon")))

    def tensors(self):
        return self.hist, self.fut, self.nbrs, self.nbrs_mask, self.lat, self.lon

    @staticmethod
    def from_samples(s: SampleSet) -> "Batch":
        return Batch(torch.from_numpy(np.ascontiguousarray(s.hist, np.float32)),
                     torch.from_numpy(np.ascontiguousarray(s.fut, np.float32)),
                     torch.from_numpy(np.ascontiguousarray(s.nbrs, np.float32)),
                     torch.from_numpy(np.ascontiguousarray(s.nbrs_mask, bool)),
                     torch.from_numpy(s.lat.astype(np.int64)), torch.from_numpy(s.lon.astype(np.int64)))


def load_split(dirs, split: str) -> SampleSet:
    """Concatenate DIR/<split>.npz over prepared directories (or .npz files given directly)."""
    sets = []
    for d in dirs:
        p = Path(d)
        f = p if p.suffix == ".npz" else p / f"{split}.npz"
        if not f.exists():
            raise DataFormatError(f"{f}: not found; expected the output of `c2ftp prepare`")
        sets.append(SampleSet.load(f))
    return SampleSet.concat(sets)
