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
- ``bend``: the whole scene laid onto a bent road -- straight, an arc of curvature kappa
  through some angle, straight again -- keeping every vehicle's lane offset and its speed along
  its lane (rules (1)-(3) of ``bend``), then put back in the target's frame (origin at the
  target now, +y its heading: the frame a tracker heading gives). The radius fits the target's
  speed: |kappa| = a_lat / v^2 for a lateral acceleration a_lat drawn in the range drivers use
  (``Augment.bend_lat_acc``), capped at 1 / ``BEND_MIN_RADIUS_M``. Neighbours are re-binned by
  their new present dy (their lane column kept).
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


BEND_MIN_RADIUS_M = 15.0  # no tighter arc: the outer neighbour lane (|x| < ~6 m) stays unfolded
BEND_MIN_SPEED_MPS = 2.0  # slower targets are not bent (no speed to fit a radius to)


def bend_path(y: np.ndarray, kappa: np.ndarray, s0: np.ndarray, angle: np.ndarray):
    """The bent road's centre line at arc length ``y`` -> (point [..., 2], heading psi [...]),
    the arrays broadcast together (rule (1) of ``bend``)."""
    y, kappa, s0, angle = np.broadcast_arrays(*(np.asarray(a, np.float64) for a in (y, kappa, s0, angle)))
    safe = np.where(kappa == 0.0, 1.0, kappa)
    arc = np.where(kappa == 0.0, 0.0, np.clip(y - s0, 0.0, angle / np.abs(safe)))  # arc length on the bend
    psi = kappa * arc
    r = 1.0 / safe
    cx = np.where(kappa == 0.0, 0.0, -r * (1.0 - np.cos(psi)))
    cy = np.where(kappa == 0.0, y, np.minimum(y, s0) + r * np.sin(psi))
    rest = np.where(kappa == 0.0, 0.0, y - np.minimum(y, s0) - arc)  # straight on after the bend
    px, py = cx - rest * np.sin(psi), cy + rest * np.cos(psi)
    return np.stack([px, py], -1), psi


def bend(hist, fut, nbrs, nbrs_mask, kappa: np.ndarray, s0: np.ndarray, angle: np.ndarray,
         spec: FeatureSpec = DEFAULT_SPEC):
    """Every array mapped onto a bent road: straight up to arc length ``s0`` [B] (m, along the
    target's y; < 0: the bend began in the past), an arc of signed curvature ``kappa`` [B] (1/m,
    > 0 to the left; 0: unchanged) turning through ``angle`` [B] (rad), then straight on ->
    (hist, fut, nbrs, nbrs_mask), neighbours re-binned.

    (1) The centre line C(s) starts at the origin along +y; its heading psi(s) (from +y toward
        -x) grows at kappa per metre on s0 .. s0 + angle / |kappa| and is constant elsewhere.
    (2) A point (x, y) goes to C(y) + x (cos psi(y), sin psi(y)): arc length y along the road,
        lateral offset x to its right; every vehicle keeps its lane and its speed along it
        (scaled by 1 + kappa x on the bend).
    (3) The sample is put back in the target's frame: the target's image now, C(0), becomes the
        origin and its heading psi(0) the +y axis (no change when s0 >= 0).
    """
    k = np.asarray(kappa, np.float64)
    s0, angle = np.asarray(s0, np.float64), np.asarray(angle, np.float64)
    o, psi0 = bend_path(np.zeros_like(k), k, s0, angle)
    c, sn = np.cos(psi0), np.sin(psi0)

    def warp(a, lead):
        a = np.asarray(a, np.float64)
        ex = (slice(None),) + (None,) * lead
        pt, psi = bend_path(a[..., 1], k[ex], s0[ex], angle[ex])
        q = pt + a[..., :1] * np.stack([np.cos(psi), np.sin(psi)], -1) - o[ex + (slice(None),)]
        # rotate by -psi0: the target's heading back onto +y (rule (3))
        return np.stack([c[ex] * q[..., 0] + sn[ex] * q[..., 1], -sn[ex] * q[..., 0] + c[ex] * q[..., 1]], -1)

    h = warp(hist, 1).astype(np.float32)
    f = warp(fut, 1).astype(np.float32)
    nb = warp(nbrs, 2).astype(np.float32)  # empty slots: rebin_rows zeroes them
    nb, m = rebin_rows(nb, nbrs_mask, spec)
    return h, f, nb, m


def bend_curvature(hist, lat_acc: np.ndarray, sign: np.ndarray, dt_s: float = DEFAULT_SPEC.dt_s) -> np.ndarray:
    """[B] signed curvature for a lateral acceleration ``lat_acc`` [B] (m/s^2) at each target's
    present speed (its last history step): sign * min(a / v^2, 1 / BEND_MIN_RADIUS_M); 0 for a
    target slower than BEND_MIN_SPEED_MPS."""
    h = np.asarray(hist, np.float64)
    v = np.linalg.norm(h[:, -1] - h[:, -2], axis=-1) / dt_s
    kappa = np.minimum(np.asarray(lat_acc, np.float64) / np.maximum(v, BEND_MIN_SPEED_MPS) ** 2, 1.0 / BEND_MIN_RADIUS_M)
    return np.where(v >= BEND_MIN_SPEED_MPS, np.sign(sign) * kappa, 0.0)


@dataclass(frozen=True)
class Augment:
    """Probabilities / ranges of the four transforms (TrainConfig.aug_*); all 0: identity.
    ``bend_p``: the share of samples bent, left or right alike, with a lateral acceleration
    uniform on ``bend_lat_acc`` (m/s^2), the bend beginning uniform on ``bend_start_s`` (s from
    now at the present speed; < 0: in the history) and turning through ``bend_angle_rad``;
    ``bend_min_yaw_rate_rad_s``: the lateral acceleration raised to at least speed x this (capped
    at the range's top), so that a bend the history shows turns it visibly (0: as drawn)."""
    mirror_p: float = 0.0
    speed_range: float = 0.0
    truncate_p: float = 0.0
    bend_p: float = 0.0
    bend_lat_acc: tuple = (0.5, 3.0)
    bend_start_s: tuple = (-3.0, 4.0)
    bend_angle_rad: tuple = (np.pi / 4, np.pi)
    bend_min_yaw_rate_rad_s: float = 0.0
    spec: FeatureSpec = DEFAULT_SPEC

    @property
    def active(self) -> bool:
        return bool(self.mirror_p or self.speed_range or self.truncate_p or self.bend_p)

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
        if self.bend_p:
            sel = rng.random(b) < self.bend_p
            lo, hi = self.bend_lat_acc
            v_now = np.linalg.norm(h[:, -1] - h[:, -2], axis=-1) / self.spec.dt_s  # each target's present speed
            acc = rng.uniform(lo, hi, size=b)
            if self.bend_min_yaw_rate_rad_s:
                acc = np.maximum(acc, np.minimum(v_now * self.bend_min_yaw_rate_rad_s, hi))
            kappa = bend_curvature(h, acc, rng.choice([-1.0, 1.0], size=b), self.spec.dt_s)
            sel &= kappa != 0.0
            if sel.any():
                h, f, nb, m = (a.copy() for a in (h, f, nb, m))
                t0 = rng.uniform(*self.bend_start_s, size=b)[sel]  # the bend begins t0 s from now
                angle = rng.uniform(*self.bend_angle_rad, size=b)[sel]
                h[sel], f[sel], nb[sel], m[sel] = bend(h[sel], f[sel], nb[sel], m[sel], kappa[sel], v_now[sel] * t0, angle,
                                                       self.spec)
        if self.truncate_p:
            n, c = self.spec.num_hist_steps, nb.shape[1]
            h = truncate(h, self.kept_steps(rng, b), self.spec)
            keep = self.kept_steps(rng, b * c)
            keep[~m.reshape(-1)] = n  # empty slots: nothing to cut (drawn all the same: the draws stay put)
            nb = truncate(nb.reshape(b * c, n, 2), keep, self.spec).reshape(nb.shape) * m[..., None, None]
        return Batch(torch.from_numpy(np.ascontiguousarray(h, np.float32)), torch.from_numpy(np.ascontiguousarray(f, np.float32)),
                     torch.from_numpy(np.ascontiguousarray(nb, np.float32)), torch.from_numpy(np.ascontiguousarray(m)),
                     torch.from_numpy(np.ascontiguousarray(lat, np.int64)), batch.lon)
