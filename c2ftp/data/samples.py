"""Track table -> samples (CS-LSTM protocol, docs/DESIGN.md §1), vectorised per recording."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from c2ftp_runtime.featurize import (DEFAULT_SPEC, FeatureSpec, featurize, grid_tracks,
                                     on_grid, window_complete)
from c2ftp_runtime.frames import to_frame

from .tracks import DataFormatError, TrackTable

LAT_KEEP, LAT_LEFT, LAT_RIGHT = 0, 1, 2
LON_NORMAL, LON_BRAKING = 0, 1
LAT_NAMES = ("keep", "left", "right")
LON_NAMES = ("normal", "braking")
LANE_HORIZON_S = 4.0
BRAKING_RATIO = 0.8
ARRAY_NAMES = ("hist", "fut", "nbrs", "nbrs_mask", "lat", "lon", "recording", "vehicle_id", "t_s")


@dataclass
class SampleSet:
    """Arrays of one split; shapes [N, 16, 2], [N, 25, 2], [N, 39, 16, 2], [N, 39]."""

    hist: np.ndarray
    fut: np.ndarray
    nbrs: np.ndarray
    nbrs_mask: np.ndarray
    lat: np.ndarray
    lon: np.ndarray
    recording: np.ndarray
    vehicle_id: np.ndarray
    t_s: np.ndarray

    def __len__(self) -> int:
        return int(self.hist.shape[0])

    def arrays(self) -> dict:
        return {k: getattr(self, k) for k in ARRAY_NAMES}

    def subset(self, idx) -> "SampleSet":
        return SampleSet(**{k: v[idx] for k, v in self.arrays().items()})

    @staticmethod
    def concat(sets: list["SampleSet"]) -> "SampleSet":
        return SampleSet(**{k: np.concatenate([getattr(s, k) for s in sets]) for k in ARRAY_NAMES})

    @staticmethod
    def load(path) -> "SampleSet":
        with np.load(path, allow_pickle=False) as z:
            missing = [k for k in ARRAY_NAMES if k not in z.files]
            if missing:
                raise DataFormatError(f"{path}: missing arrays {missing}; expected {list(ARRAY_NAMES)}")
            try:
                return SampleSet(**{k: z[k] for k in ARRAY_NAMES})
            except ValueError as e:  # an object array: a pickle, which is never loaded
                raise DataFormatError(f"{path}: an array is pickled Python objects ({e}); expected "
                                      "plain numeric and string arrays as `c2ftp prepare` writes") from None


def _labels(g, av, as_, v_hist, v_fut, spec: FeatureSpec):
    """lat from the lane at t vs t±4 s (track end if sooner); lon from the ratio of the
    speeds along the target's direction of travel (future 5 s vs history 3 s)."""
    h = int(round(LANE_HORIZON_S / spec.dt_s))
    present = g.present
    v_n, s_n = present.shape
    # contiguous run bounds of each anchor (first/last present step of its run)
    # vectorised: run starts/ends per vehicle row
    idx = np.arange(s_n)
    start_mark = present & ~np.concatenate([np.zeros((v_n, 1), bool), present[:, :-1]], axis=1)
    end_mark = present & ~np.concatenate([present[:, 1:], np.zeros((v_n, 1), bool)], axis=1)
    run_first = np.maximum.accumulate(np.where(start_mark, idx, -1), axis=1)
    run_last = np.minimum.accumulate(np.where(end_mark, idx, s_n)[:, ::-1], axis=1)[:, ::-1]
    first = run_first[av, as_]
    last = run_last[av, as_]
    lb = np.maximum(as_ - h, first)
    ub = np.minimum(as_ + h, last)
    lane_now = g.lane[g.row[av, as_]]
    lane_lb = g.lane[g.row[av, lb]]
    lane_ub = g.lane[g.row[av, ub]]
    lat = np.full(av.shape, LAT_KEEP, dtype=np.int64)
    lat[(lane_ub > lane_now) | (lane_now > lane_lb)] = LAT_RIGHT
    left = (lane_ub < lane_now) | (lane_now < lane_lb)
    lat[left & (lat == LAT_KEEP)] = LAT_LEFT
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = v_fut / v_hist
    lon = np.where((v_hist > 0) & (ratio < BRAKING_RATIO), LON_BRAKING, LON_NORMAL).astype(np.int64)
    return lat, lon


def build_recording(recording: str, vehicle_id, t_s, x_m, y_m, lane,
                    spec: FeatureSpec = DEFAULT_SPEC, heading_rad=None) -> SampleSet:
    """All samples of one recording: every (vehicle, step) with full history and future,
    each in its target's frame (c2ftp_runtime/frames.py)."""
    steps, keep = on_grid(np.asarray(t_s, np.float64), spec.dt_s)
    g = grid_tracks(vehicle_id[keep], steps[keep], x_m[keep], y_m[keep], lane[keep],
                    None if heading_rad is None else np.asarray(heading_rad)[keep])
    full = window_complete(g.present, spec.num_hist_steps - 1, spec.num_fut_steps)
    av, as_ = np.nonzero(full)
    feats = featurize(g, av, as_, spec)
    o, f = feats.origin_xy, feats.forward_xy
    frows = g.row[av[:, None], as_[:, None] + np.arange(1, spec.num_fut_steps + 1)[None, :]]
    fx, fy = to_frame(o[:, :1], o[:, 1:], f[:, :1], f[:, 1:], g.x[frows], g.y[frows])
    fut = np.stack([fx, fy], axis=-1)
    th, tf = spec.num_hist_steps - 1, spec.num_fut_steps
    first = g.row[av, as_ - th]
    _, hy0 = to_frame(o[:, 0], o[:, 1], f[:, 0], f[:, 1], g.x[first], g.y[first])
    lat, lon = _labels(g, av, as_, -hy0 / (th * spec.dt_s), fy[:, -1] / (tf * spec.dt_s), spec)
    return SampleSet(hist=feats.hist, fut=fut.astype(np.float32), nbrs=feats.nbrs,
                     nbrs_mask=feats.nbrs_mask, lat=lat, lon=lon,
                     recording=np.full(av.shape[0], recording),
                     vehicle_id=g.vehicle_ids[av],
                     t_s=(as_ + g.step0) * spec.dt_s)


def build_samples(tracks: TrackTable, spec: FeatureSpec = DEFAULT_SPEC, progress=None) -> SampleSet:
    recs = np.unique(tracks.recording)
    out = []
    for r in recs:
        m = tracks.recording == r
        out.append(build_recording(str(r), tracks.vehicle_id[m], tracks.t_s[m], tracks.x_m[m],
                                   tracks.y_m[m], tracks.lane[m], spec,
                                   None if tracks.heading_rad is None else tracks.heading_rad[m]))
        if progress is not None:
            progress(1)
    return SampleSet.concat(out)


def split_masks(samples: SampleSet, by: str = "vehicle") -> dict[str, np.ndarray]:
    """70 / 10 / 20 % train / val / test: by vehicle id within each recording, or by
    recording (CommonRoad scenes) in sorted order."""
    masks = {k: np.zeros(len(samples), dtype=bool) for k in ("train", "val", "test")}
    def assign(keys, key_of_sample, sel):
        n = keys.shape[0]
        a, b = int(np.floor(0.7 * n)), int(np.floor(0.8 * n))
        for name, part in (("train", keys[:a]), ("val", keys[a:b]), ("test", keys[b:])):
            masks[name] |= sel & np.isin(key_of_sample, part)
    if by == "recording":
        assign(np.unique(samples.recording), samples.recording, np.ones(len(samples), bool))
    elif by == "vehicle":
        for r in np.unique(samples.recording):
            sel = samples.recording == r
            assign(np.unique(samples.vehicle_id[sel]), samples.vehicle_id, sel)
    else:
        raise ValueError(f"split by {by!r}; expected 'vehicle' or 'recording'")
    return masks
