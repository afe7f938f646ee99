"""Training-time augmentation of batches (docs/DESIGN.md §4, "Augmentation"), numpy on CPU.

Three transforms, each exact for the sample's own geometry (target frame: x to the right of
travel, y along it; lane columns left / own / right; cell = col * rows + row):

- ``speed_scale``: every y (history, future, neighbours) times one factor s per sample, drawn
  uniformly from [1 - r, 1 + r]: speeds, gaps and accelerations scale together. Neighbours
  are re-binned into rows by the data's rule (row = floor((dy + half) / cell + 0.5) of the
  present dy); one leaving the grid or landing on the target's cell is dropped, and of two
  landing on one cell the one closer to the cell centre is kept (the featurizer's rule).
  Exact for s >= 1; for s < 1 the vehicles that scaling would bring in from beyond the grid
  were never stored, so the band s * half .. half stays empty (rows 0 and 12 for s < 0.917).
- ``mirror``: x -> -x, lane columns left <-> right, lateral labels left <-> right. Traffic
  then keeps to the left; left and right lane changes trade places. (A sample whose lanes
  show both a left and a right change is labelled right by the data's rule, so its mirror
  reads left where re-labelling the mirrored scene would again say right: rare.)
- ``truncate``: a history cut to its last m steps (m from the runtime's shortest accepted
  history, ``ResampleRule.min_history_s``, to one step short of full) and filled by the
  runtime's rule for short histories (``c2ftp_runtime.resample.fill_history``), so that the
  model sees what the live runtime gives it; targets and each neighbour independently.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from c2ftp_runtime.featurize import DEFAULT_SPEC, FeatureSpec
from c2ftp_runtime.resample import ResampleRule, fill_history

from .batches import Batch
from .samples import LAT_LEFT, LAT_RIGHT


def rebin_rows(nbrs: np.ndarray, nbrs_mask: np.ndarray, spec: FeatureSpec = DEFAULT_SPEC):
    """Neighbours [B, C, T, 2] whose y changed -> (nbrs, nbrs_mask) with each one in the row
    of its present dy (same lane column), dropped off the grid / on the target's cell, the
    one closer to the centre kept where two share a cell."""
    b, c = nbrs_mask.shape
    col = np.arange(c) // spec.grid_rows
    dy = nbrs[:, :, -1, 1]
    rowpos = (dy + spec.half_range_m) / spec.cell_m
    row = np.floor(rowpos + 0.5).astype(np.int64)
    cell = col[None, :] * spec.grid_rows + row
    # |dy| < half range puts rowpos in (0, rows - 1), so the row is on the grid
    ok = nbrs_mask & (np.abs(dy) < spec.half_range_m) & (cell != spec.target_cell)
    bi, ci = np.nonzero(ok)
    nc, dist = cell[bi, ci], np.abs(rowpos - row)[bi, ci]
    order = np.lexsort((ci, dist, nc, bi))
    bi, ci, nc = bi[order], ci[order], nc[order]
    first = np.ones(bi.shape[0], dtype=bool)
    first[1:] = (bi[1:] != bi[:-1]) | (nc[1:] != nc[:-1])
    out = np.zeros_like(nbrs)
    mask = np.zeros_like(nbrs_mask)
    out[bi[first], nc[first]] = nbrs[bi[first], ci[first]]
    mask[bi[first], nc[first]] = True
    return out, mask


def speed_scale(hist, fut, nbrs, nbrs_mask, factor: np.ndarray, spec: FeatureSpec = DEFAULT_SPEC):
    """y of every array times ``factor`` [B] (neighbours re-binned) -> (hist, fut, nbrs, nbrs_mask)."""
    f = np.asarray(factor, np.float32)
    hist, fut, nbrs = hist.copy(), fut.copy(), nbrs.copy()
    hist[..., 1] *= f[:, None]
    fut[..., 1] *= f[:, None]
    nbrs[..., 1] *= f[:, None, None]
    nbrs, nbrs_mask = rebin_rows(nbrs, nbrs_mask, spec)
    return hist, fut, nbrs, nbrs_mask


def mirror(hist, fut, nbrs, nbrs_mask, lat, spec: FeatureSpec = DEFAULT_SPEC):
    """x -> -x with lane columns and lateral labels swapped left <-> right (all samples given)."""
    hist, fut = hist * np.array([-1, 1], np.float32), fut * np.array([-1, 1], np.float32)
    r, cols = spec.grid_rows, spec.grid_cols
    flip = np.concatenate([np.arange(r) + (cols - 1 - c) * r for c in range(cols)])  # new cell -> old cell
    nbrs = nbrs[:, flip] * np.array([-1, 1], np.float32)
    nbrs_mask = nbrs_mask[:, flip]
    lat = np.where(lat == LAT_LEFT, LAT_RIGHT, np.where(lat == LAT_RIGHT, LAT_LEFT, lat))
    return hist, fut, nbrs, nbrs_mask, lat


def truncate(tracks: np.ndarray, steps: np.ndarray, spec: FeatureSpec = DEFAULT_SPEC) -> np.ndarray:
    """tracks [N, T_h, 2], steps [N] kept steps (m = T_h: unchanged) -> [N, T_h, 2] with the
    first T_h - m steps replaced by the runtime's fill (fill_history)."""
    out = tracks.copy()
    n = spec.num_hist_steps
    for m in np.unique(steps):
        if m >= n:
            continue
        sel = np.flatnonzero(steps == m)
        out[sel] = fill_history(tracks[sel, n - m:], n, spec.dt_s).astype(tracks.dtype)
    return out


@dataclass(frozen=True)
class Augment:
    """Probabilities / ranges of the three transforms (TrainConfig.aug_*); all 0: identity."""
    mirror_p: float = 0.0
    speed_range: float = 0.0
    truncate_p: float = 0.0
    spec: FeatureSpec = DEFAULT_SPEC

    @property
    def active(self) -> bool:
        return bool(self.mirror_p or self.speed_range or self.truncate_p)

    def min_steps(self) -> int:
        return int(round(ResampleRule.min_history_s / self.spec.dt_s)) + 1  # the runtime's default

    def speed_factors(self, rng: np.random.Generator, size: int) -> np.ndarray:
        """[size] factors, uniform on [1 - speed_range, 1 + speed_range]."""
        return rng.uniform(1.0 - self.speed_range, 1.0 + self.speed_range, size=size)

    def kept_steps(self, rng: np.random.Generator, size: int) -> np.ndarray:
        """[size] history steps kept: with probability truncate_p uniform on min_steps() ..
        T_h - 1, else all T_h."""
        n = self.spec.num_hist_steps
        return np.where(rng.random(size) < self.truncate_p, rng.integers(self.min_steps(), n, size=size), n)

    def __call__(self, batch: Batch, rng: np.random.Generator) -> Batch:
        if not self.active:
            return batch
        h, f, nb, m = (batch.hist.numpy(), batch.fut.numpy(), batch.nbrs.numpy(), batch.nbrs_mask.numpy())
        lat = batch.lat.numpy()
        b = h.shape[0]
        if self.speed_range:
            h, f, nb, m = speed_scale(h, f, nb, m, self.speed_factors(rng, b), self.spec)
        if self.mirror_p:
            sel = rng.random(b) < self.mirror_p
            if sel.any():
                h, f, nb, m, lat = (a.copy() for a in (h, f, nb, m, lat))
                h[sel], f[sel], nb[sel], m[sel], lat[sel] = mirror(h[sel], f[sel], nb[sel], m[sel], lat[sel], self.spec)
        if self.truncate_p:
            n, c = self.spec.num_hist_steps, nb.shape[1]
            h = truncate(h, self.kept_steps(rng, b), self.spec)
            keep = self.kept_steps(rng, b * c)
            keep[~m.reshape(-1)] = n  # empty slots: nothing to cut (drawn all the same: the draws stay put)
            nb = truncate(nb.reshape(b * c, n, 2), keep, self.spec).reshape(nb.shape) * m[..., None, None]
        return Batch(torch.from_numpy(np.ascontiguousarray(h, np.float32)), torch.from_numpy(np.ascontiguousarray(f, np.float32)),
                     torch.from_numpy(np.ascontiguousarray(nb, np.float32)), torch.from_numpy(np.ascontiguousarray(m)),
                     torch.from_numpy(np.ascontiguousarray(lat, np.int64)), batch.lon)
