"""Predictor: bundle -> coarse -> mode + K samples -> context once -> tau estimator steps."""
from __future__ import annotations

import threading
import time
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path

import numpy as np

from .errors import BundleError, InputError
from . import backends as bk
from .manifest import graph_path, load_manifest, schedule_from
from .sampling import NOISES, PLACEMENTS, check_choice, draw_samples, mixture_mean
from .featurize import check_track_arrays
from .frames import from_frame
from .lane_paths import LanePathMix, mix_lane_paths, paths_in_frames, paths_per_target
from .resample import TOO_SHORT, Resampled, ResampleRule, resample_tracks
from .plausibility import check_inputs, check_tracks
from .parallel import SplitChooser, Workers, runs, split_even, split_weighted, usable_cores
from .session import Session, check_providers
from .sideways import SidewaysMix, mix_sideways
from .turns import mix_in


# targets per internal chunk of a call: bounds the memory of big calls (docs/RESULTS.md, "Memory")
DEFAULT_MAX_BATCH = 128
# raw tracks (predict_tracks, ScenePredictor; resample.py): gaps up to this long are bridged
# by interpolation, longer ones split a track; histories of at least this long are predicted
DEFAULT_MAX_GAP_S = ResampleRule.max_gap_s
DEFAULT_MIN_HISTORY_S = ResampleRule.min_history_s
SEED_MAX = 0xFFFF_FFFF_FFFF_FFFF  # Philox4x32 keys are 64 bits (2**64 - 1)
# threads=None: this many cores for one call (the usable cores, at most 2: measured on 2 cores,
# benchmarks/results/edge_calls*.json; more were not measured)
MAX_DEFAULT_THREADS = 2
# a call is split into parts of at least this many targets (smaller parts repeat the graphs'
# per-call overheads, ~0.45 ms per coarse + context call and ~0.07 ms per estimator call, for
# parts of ~0.4 ms of graph work per target; parallel.SplitChooser decides above it)
MIN_PART_TARGETS = 8
# the coarse graph's work per target ~ 1 + SLOT_WORK * its slots (splits parts of equal work)
SLOT_WORK = 0.25
# a target's reverse step costs ~ STEP_WORK x its coarse + context graphs (1.8, 64 targets, one
# thread: 0.066 ms a target-step against 0.54 ms a target; benchmarks/results/latency_1_8.json):
# the SplitChooser compares calls by wall ms per (targets + STEP_WORK * target steps)
STEP_WORK = 0.12
# calls of up to this many targets keep their estimator buffers and bindings (per thread)
KEEP_BUFFERS_UP_TO = 8
CONCAT_FIELDS = ("trajectories", "mode_probs", "coarse", "mode", "coarse_samples", "steps", "kinematic",
                 "lane_path_samples")


def _flat(a: np.ndarray) -> np.ndarray:
    """[B, K, T, 2] -> a [B, K, T * 2] view (C-contiguous input)."""
    return a.reshape(a.shape[0], a.shape[1], -1)


def default_threads() -> int:
    return min(MAX_DEFAULT_THREADS, usable_cores())


def _is_int(v) -> bool:
    return isinstance(v, (int, np.integer)) and not isinstance(v, bool)


def check_seed(seed) -> int:
    if not _is_int(seed) or not 0 <= int(seed) <= SEED_MAX:
        raise InputError(f"seed={seed!r}; expected an integer in 0..2**64-1")
    return int(seed)


@dataclass
class Prediction:
    trajectories: np.ndarray  # [B, K, 25, 2] float32, m, target frame (refined)
    mode_probs: np.ndarray  # [B, 6] float32, P(lat) P(lon), m = lat * 2 + lon
    coarse: np.ndarray  # [B, 6, 25, 5] float32: mu_x, mu_y, sigma_x, sigma_y, rho
    mode: np.ndarray  # [B] int64, the most probable mode
    coarse_samples: np.ndarray  # [B, K, 25, 2] float32, the K samples before refinement
    steps: np.ndarray | None = None  # [B] int64, the reverse steps each target got (0: coarse samples)
    # [B] int64: how many of each target's K trajectories (its last ones) are kinematic rollouts
    # rather than the model's: of its turning history (turns.py; 0 for bundles without the rule)
    # or along its heading where its history moves sideways (sideways.py)
    kinematic: np.ndarray | None = None
    # [B] int64: how many of its last trajectories follow the caller's lane paths (lane_paths.py)
    lane_path_samples: np.ndarray | None = None
    # the call's wall ms (wall_ms; by phase: graphs_ms, samples_ms, steps_ms), the ms spent in
    # each graph summed over the parts run at once (coarse_cpu_ms, context_cpu_ms,
    # estimator_cpu_ms), parts, target_steps = sum(steps)
    timing: dict | None = None

    @property
    def coarse_mean(self) -> np.ndarray:
        """[B, 25, 2] float32, m, target frame: the mean of the coarse mixture,
        sum_m P(m) mu_m -- the point forecast (the squared-error-optimal one under the model)."""
        return mixture_mean(self.coarse, self.mode_probs).astype(np.float32)

    @property
    def mode_mean(self) -> np.ndarray:
        """[B, 25, 2] float32, m, target frame: the most probable mode's mean (the paper's
        RMSE convention)."""
        return self.coarse[np.arange(self.mode.size), self.mode, :, :2]


@dataclass
class TrackPrediction:
    """Predictions of a scene's vehicles: ``prediction`` in each target's frame, and the
    same trajectories in the caller's frame through ``to_caller`` / ``trajectories_xy``."""

    vehicle_ids: np.ndarray  # [B] the vehicles predicted (present, with enough history)
    prediction: Prediction
    hist: np.ndarray  # [B, 16, 2] the featurized inputs, target frame
    origin_xy: np.ndarray  # [B, 2] float64, each target's position now, caller's frame
    forward_xy: np.ndarray  # [B, 2] float64, its unit direction of travel, caller's frame
    status: np.ndarray | None = None  # [B] "full" or "short" (resample.py)
    history_s: np.ndarray | None = None  # [B] seconds of history its track covered
    too_short_ids: np.ndarray | None = None  # present vehicles not predicted (< min_history_s)
    t_now: float | None = None  # the time predicted from

    def to_caller(self, points: np.ndarray) -> np.ndarray:
        """Target-frame points [B, ..., 2] -> the caller's frame (float64)."""
        pts = np.asarray(points, dtype=np.float64)
        if pts.ndim < 2 or pts.shape[0] != self.origin_xy.shape[0] or pts.shape[-1] != 2:
            raise InputError(f"points have shape {pts.shape}; expected [{self.origin_xy.shape[0]}, ..., 2]")
        shape = (pts.shape[0],) + (1,) * (pts.ndim - 2)
        o = self.origin_xy.reshape(shape + (2,))
        f = self.forward_xy.reshape(shape + (2,))
        x, y = from_frame(o[..., 0], o[..., 1], f[..., 0], f[..., 1], pts[..., 0], pts[..., 1])
        return np.stack([x, y], axis=-1)

    @cached_property
    def trajectories_xy(self) -> np.ndarray:
        """[B, K, 25, 2] float64, m: the refined trajectories in the caller's frame (computed
        once, on first use)."""
        return self.to_caller(self.prediction.trajectories)


class Predictor:
    """Torch-free C2F-TP inference over the three ONNX graphs of a bundle.

    Thread-safe: a call keeps its buffers and its generator to itself (small calls reuse
    their calling thread's own estimator buffers; concurrent calls share the workers and the
    sessions, which onnxruntime runs concurrently). ``seed`` fixes the
    noise of every call (override per call with ``predict(..., seed=...)``); target i of a
    call draws its noise from (seed, i) alone. ``max_batch`` bounds the targets per internal
    chunk of a call. ``placement`` says which modes the K samples come from
    (sampling.sample_modes); None takes the bundle's (Manifest.placement).
    ``noise`` says how the K samples' standard-normal pairs are drawn: "independent", or
    "latin_hypercube" (sampling.latin_hypercube: stratified within each mode's samples);
    None takes the bundle's (Manifest.noise). ``steps`` (tau) and ``k``: None takes the
    bundle's ``diffusion.default_steps`` and ``diffusion.k``.
    ``max_gap_s`` and ``min_history_s``: the resampling rule of raw tracks (resample.py).
    ``threads``: the cores one call may use (None: ``default_threads()``, the usable cores up
    to 2): a call of at least 2 * MIN_PART_TARGETS targets is split into up to ``threads``
    contiguous parts run at once, each on its own onnxruntime sessions (one intra-op thread,
    spinning off; parallel.py), while splitting measures faster than not (``adaptive``;
    False: always split). The coarse and context graphs run per occupied-cell count, so no
    empty neighbour slot is encoded and each target's outputs are those it gets alone (bit
    for bit); they do not depend on ``threads``, the split or the batch.
    """

    def __init__(self, bundle_dir, steps: int | None = None, k: int | None = None, threads: int | None = None,
                 seed: int = 0, verify_hashes: bool = True, max_batch: int = DEFAULT_MAX_BATCH,
                 plausibility: bool = True, providers=None, placement: str | None = None,
                 noise: str | None = None, max_gap_s: float = DEFAULT_MAX_GAP_S,
                 min_history_s: float = DEFAULT_MIN_HISTORY_S, adaptive: bool = True,
                 lane_path_mix: LanePathMix | None = None, sideways_mix: SidewaysMix | None = None):
        self.bundle_dir = Path(bundle_dir)
        m = self.manifest = load_manifest(self.bundle_dir, verify_hashes)
        d = m.diffusion
        placement = m.placement if placement is None else placement
        check_choice("placement", placement, PLACEMENTS)
        self.placement = placement
        noise = m.noise if noise is None else noise
        check_choice("noise", noise, NOISES)
        self.noise = noise
        self.scheduler = d.scheduler()
        steps = d.default_steps if steps is None else steps
        k = d.k if k is None else k
        if not _is_int(steps) or not 1 <= steps <= self.scheduler.num_steps:
            raise InputError(f"steps={steps!r}; expected an integer in 1..{self.scheduler.num_steps} "
                             f"(tabulated in the bundle: {sorted(d.schedules)}, default {d.default_steps})")
        if not _is_int(k) or k < 1:
            raise InputError(f"k={k!r}; expected a positive integer (bundle default {d.k})")
        check_seed(seed)
        if not _is_int(max_batch) or max_batch < 1:
            raise InputError(f"max_batch={max_batch!r}; expected a positive integer (targets per internal chunk)")
        self.max_batch = int(max_batch)
        self.plausibility = bool(plausibility)
        if lane_path_mix is not None and not isinstance(lane_path_mix, LanePathMix):
            raise InputError(f"lane_path_mix={lane_path_mix!r}; expected a LanePathMix or None (its defaults)")
        self.lane_path_mix = LanePathMix() if lane_path_mix is None else lane_path_mix  # lane_paths.py
        if sideways_mix is not None and not isinstance(sideways_mix, SidewaysMix):
            raise InputError(f"sideways_mix={sideways_mix!r}; expected a SidewaysMix or None (its defaults)")
        self.sideways_mix = SidewaysMix() if sideways_mix is None else sideways_mix  # sideways.py
        if threads is not None and (not _is_int(threads) or threads < 1):
            raise InputError(f"threads={threads!r}; expected a positive integer or None (the default, "
                             f"{default_threads()} here)")
        self.threads = default_threads() if threads is None else int(threads)  # cores for one call
        self.steps, self.k, self.seed = int(steps), int(k), int(seed)
        self.spec = m.feature_spec
        self.max_gap_s, self.min_history_s = float(max_gap_s), float(min_history_s)
        self.resample_rule()  # refuses bad limits now, naming them
        self.scale = np.asarray(m.scale, dtype=np.float32)
        w = m.diffusion.refine_blend
        self.refine_blend = None if w is None else np.asarray(w, dtype=np.float32)  # [T_f] or None
        # the same per flattened future value (step-major, axis-minor: [.., T_f * 2]): numpy's
        # broadcast of a [2] or [T_f, 1] factor over [.., 2] rows runs an inner loop of 2 values,
        # ~13 x slower at 64 targets than over rows of T_f * 2 (the same products)
        self._scale_flat = np.tile(self.scale, self.spec.num_fut_steps)
        self._blend_flat = None if w is None else np.repeat(self.refine_blend, 2)
        self._schedules: dict = {}
        self._t, self._beta, self._a, self._b, self._c = self.schedule(self.steps)
        # 1.0 bundles take the dense 39-cell grid; 1.1 bundles the packed slots (slots.py)
        self.neighbour_encoding = m.neighbour_encoding
        self.estimator_kind = m.estimator_kind
        self.providers = check_providers(providers)
        # one set of sessions per worker: (coarse, context, estimator), one thread each, no spinning
        self.sessions = [tuple(Session(graph_path(self.bundle_dir, m.graphs[role]["file"], role), m.graphs[role], 1,
                                       self.providers, spinning=False)
                               for role in ("coarse", "context", "estimator"))
                         for _ in range(self.threads)]
        self.coarse, self.context, self.estimator = self.sessions[0]
        # the estimator with B = 1, K = k fixed, for calls of one target: 13 % faster a call, the
        # same outputs bit for bit (test_packed_slots: each target's outputs alone = in a batch)
        est = m.graphs["estimator"]
        self.estimator_one = [Session(graph_path(self.bundle_dir, est["file"], "estimator"), est, 1, self.providers,
                                      spinning=False, dims={"B": 1, "K": self.k}) for _ in range(self.threads)]
        self._workers = Workers(self.threads)
        # split a call only while that measures faster (parallel.SplitChooser); adaptive=False: always
        self.adaptive = bool(adaptive)
        self._chooser = SplitChooser()
        self._local = threading.local()  # per thread: small calls' estimator buffers and bindings

    def parts(self, b: int) -> list[tuple[int, int]]:
        """The contiguous parts [(start, stop)] a chunk of ``b`` targets runs in at once."""
        return split_even(b, max(1, min(self.threads, b // MIN_PART_TARGETS)))

    def _validate(self, hist, nbrs, nbrs_mask):
        s = self.spec
        want = {"hist": (hist, np.float32, ("B", s.num_hist_steps, 2)),
                "nbrs": (nbrs, np.float32, ("B", s.num_cells, s.num_hist_steps, 2)),
                "nbrs_mask": (nbrs_mask, np.bool_, ("B", s.num_cells))}
        b = None
        for name, (a, dt, shape) in want.items():
            if not isinstance(a, np.ndarray):
                raise InputError(f"{name}: expected a numpy array of shape {list(shape)}, got {type(a).__name__}")
            if a.dtype != dt:
                raise InputError(f"{name}: dtype {a.dtype}; expected {np.dtype(dt)}")
            if a.ndim != len(shape) or tuple(a.shape[1:]) != shape[1:]:
                raise InputError(f"{name}: shape {list(a.shape)}; expected {list(shape)}")
            if b is None:
                b = a.shape[0]
            elif a.shape[0] != b:
                raise InputError(f"{name}: batch {a.shape[0]}; expected {b} like hist")
            if dt == np.float32 and not np.all(np.isfinite(a)):
                idx = tuple(int(i) for i in np.unravel_index(int(np.flatnonzero(~np.isfinite(a))[0]), a.shape))
                raise InputError(f"{name}{list(idx)} = {float(a[idx])}: expected finite values "
                                 "(absent neighbours: zeros with nbrs_mask False)")
        if b == 0:
            raise InputError("empty batch: expected at least one target (B >= 1)")

    def graph_feeds(self, hist, nbrs, nbrs_mask) -> tuple[dict, dict]:
        """The coarse and context graphs' feeds for validated dense inputs: the dense grid
        (format 1.0) or the packed slots (1.1, slots.py)."""
        if self.neighbour_encoding == "slots":
            sl = bk.dense_to_slots(nbrs, nbrs_mask)
            return ({"hist": hist, "slot_nbrs": sl.nbrs, "slot_cell": sl.cell, "slot_mask": sl.mask},
                    {"hist": hist, "slot_nbrs": sl.nbrs, "slot_mask": sl.mask})
        feeds = {"hist": hist, "nbrs": nbrs, "nbrs_mask": nbrs_mask}
        return feeds, feeds

    def schedule(self, steps: int) -> tuple:
        """(t, beta, a, b, c) of a tau-step reverse schedule: the bundle's table, else computed
        (scheduler.py), cached."""
        sch = self._schedules.get(steps)
        if sch is None:
            d = self.manifest.diffusion
            tab = d.schedules.get(steps) or schedule_from(self.scheduler, steps)
            sch = ([int(t) for t in tab.t], np.asarray(tab.beta, dtype=np.float32), [np.float32(v) for v in tab.a],
                   [np.float32(v) for v in tab.b], [np.float32(v) for v in tab.c])
            self._schedules[steps] = sch
        return sch

    def check_steps(self, steps, b: int) -> np.ndarray:
        """Per-target reverse steps [b] int64 from None (the Predictor's), an int or an array
        of ints in 0..num_steps (0: the coarse samples, unrefined)."""
        if steps is None:
            return np.full(b, self.steps, dtype=np.int64)
        if _is_int(steps):
            if not 0 <= steps <= self.scheduler.num_steps:
                raise InputError(f"steps={steps!r}; expected an integer in 0..{self.scheduler.num_steps}")
            return np.full(b, int(steps), dtype=np.int64)
        a = np.asarray(steps)
        if a.shape != (b,) or not np.issubdtype(a.dtype, np.integer):
            raise InputError(f"steps: {a.dtype} of shape {list(a.shape)}; expected None, an integer or "
                             f"integers of shape [{b}] (one per target)")
        if a.size and not (0 <= a.min() and a.max() <= self.scheduler.num_steps):
            raise InputError(f"steps range {int(a.min())}..{int(a.max())}; expected 0..{self.scheduler.num_steps}")
        return a.astype(np.int64)

    def predict(self, hist: np.ndarray, nbrs: np.ndarray, nbrs_mask: np.ndarray,
                seed: int | None = None, first_target: int = 0, steps=None, lane_paths=None) -> Prediction:
        """hist [B,16,2] f32, nbrs [B,39,16,2] f32, nbrs_mask [B,39] bool (metres, target
        frame) -> Prediction with trajectories [B,K,25,2].

        Calls of more than ``max_batch`` targets run in chunks (bounded memory); target i's
        noise comes from (seed, first_target + i) alone, so a target's prediction does not
        depend on the batch it is in or on the chunking (a caller that feeds a long list in
        pieces passes each piece's offset as ``first_target``). ``steps``: None (the
        Predictor's tau), an int, or one int per target (0..num_steps; 0 returns the coarse
        samples): a target's output is the one it gets alone at its steps. ``lane_paths``: None, or
        one entry per target, None or a list of polylines [P, 2] (target frame, metres) of the
        lanes it can drive along: where one curves, some samples follow them (lane_paths.py)."""
        self._validate(hist, nbrs, nbrs_mask)
        if self.plausibility:
            check_inputs(hist, nbrs, nbrs_mask, self.spec)
        rng_seed = self.seed if seed is None else check_seed(seed)
        if not _is_int(first_target) or not 0 <= first_target <= SEED_MAX:
            raise InputError(f"first_target={first_target!r}; expected an integer >= 0 (the noise index of target 0)")
        first = int(first_target)
        b = hist.shape[0]
        st = self.check_steps(steps, b)
        lp = paths_per_target(lane_paths, b)
        if b <= self.max_batch:
            return self._predict_chunk(hist, nbrs, nbrs_mask, rng_seed, first, st, lp)
        parts = [self._predict_chunk(hist[a:a + self.max_batch], nbrs[a:a + self.max_batch],
                                     nbrs_mask[a:a + self.max_batch], rng_seed, first + a, st[a:a + self.max_batch],
                                     None if lp is None else lp[a:a + self.max_batch])
                 for a in range(0, b, self.max_batch)]
        out = Prediction(**{f: np.concatenate([getattr(p, f) for p in parts]) for f in CONCAT_FIELDS})
        out.timing = {k: float(sum(p.timing[k] for p in parts)) for k in parts[0].timing}
        return out

    def _predict_chunk(self, hist, nbrs, nbrs_mask, rng_seed: int, first_target: int, steps: np.ndarray,
                       lane_paths=None) -> Prediction:
        """Three phases, each split over the workers: (1) the coarse and context graphs over the
        targets grouped by occupied-cell count (each group's slot axis S = its count: no empty
        slot is encoded; S = 1 for targets without neighbours, the graphs refuse S = 0);
        (2) the K samples (the calling thread); (3) the reverse steps over parts of equal work."""
        t0 = time.perf_counter()
        b = hist.shape[0]
        n_parts = len(self.parts(b))
        split = n_parts > 1 and (not self.adaptive or self._chooser.split(b))
        n_parts = n_parts if split else 1
        counts = nbrs_mask.sum(axis=1)
        order = np.argsort(counts, kind="stable")
        if n_parts == 1:
            pieces = [order]
        else:  # a target's graph work ~ 1 + SLOT_WORK * S (measured)
            w = 1.0 + SLOT_WORK * np.maximum(counts[order], 1)
            pieces = [order[a:z] for a, z in split_weighted(w, n_parts)]
        refined = steps > 0  # the targets whose reverse steps read the context
        res, share = self._workers.map_timed(lambda w_, idx: self._graphs(w_, idx, counts[idx], hist, nbrs, nbrs_mask,
                                                                          refined), pieces)
        t1 = time.perf_counter()
        cpu = {"coarse": 0.0, "context": 0.0, "estimator": 0.0}
        if len(res) == 1 and len(res[0][0]) == 1:  # one group: the targets in order
            _, gauss, probs, chi = res[0][0][0]
        else:
            g0, p0 = res[0][0][0][1:3]
            x0 = next((x for groups, _, _ in res for _, _, _, x in groups if x is not None), None)
            gauss = np.empty((b,) + g0.shape[1:], g0.dtype)
            probs = np.empty((b,) + p0.shape[1:], p0.dtype)
            chi = None if x0 is None else np.zeros((b,) + x0.shape[1:], x0.dtype)
            for groups, _, _ in res:
                for idx, g, pr, x in groups:
                    gauss[idx], probs[idx] = g, pr
                    if x is not None:
                        chi[idx] = x
        for _, tc, tx in res:
            cpu["coarse"] += tc
            cpu["context"] += tx
        mode = probs.argmax(axis=1)
        samples = draw_samples(gauss, probs, self.k, self.placement, self.noise, rng_seed, first_target, backend=bk)
        t2 = time.perf_counter()
        live = np.flatnonzero(steps > 0) if steps.any() else steps[:0]
        if not live.size:
            traj = samples.copy()
        else:
            # by steps (most first), then target index; parts of equal sum(1 + steps)
            order = live if steps.min() == steps.max() else live[np.lexsort((live, -steps[live]))]
            if n_parts == 1 or order.size < 2:
                pieces = [order]
            else:
                pieces = [order[a:z] for a, z in split_weighted(1.0 + steps[order], n_parts)]
            res, share_r = self._workers.map_timed(lambda w_, idx: self._refine(w_, idx, steps[idx], samples, chi,
                                                                                rng_seed, first_target), pieces)
            share = min(share, share_r)
            if len(res) == 1 and order is live and live.size == b:
                traj, cpu["estimator"] = res[0][1], res[0][2]
            else:
                traj = np.empty_like(samples)
                for idx, y, te in res:
                    traj[idx] = y
                    cpu["estimator"] += te
                traj[steps == 0] = samples[steps == 0]
            if self.refine_blend is not None:  # the refinement's weight per step (manifest, 1.7)
                t_, s_ = _flat(traj), _flat(samples)
                t_[live] = s_[live] + self._blend_flat * (t_[live] - s_[live])
        model = traj
        traj, kinematic = mix_in(model, hist, self.manifest.turns, self.spec.dt_s)
        traj, kinematic = mix_sideways(traj, model, hist, self.sideways_mix, self.spec.dt_s, kinematic)
        lane_counts = np.zeros(b, np.int64)
        if lane_paths is not None:
            traj, lane_counts, kinematic = mix_lane_paths(traj, hist, lane_paths, self.lane_path_mix, self.spec.dt_s,
                                                          kinematic)
        if not np.isfinite(traj).all():  # finite inputs (checked) and a sound bundle never get here
            bad = np.flatnonzero(~np.isfinite(traj).reshape(b, -1).all(1))
            raise BundleError(f"{self.bundle_dir}: the graphs returned non-finite trajectories for targets "
                              f"{bad[:8].tolist()} of {b} (expected finite metres; a broken export: rerun "
                              f"c2ftp export --check)")
        t3 = time.perf_counter()
        wall = (t3 - t0) * 1e3
        if len(self.parts(b)) > 1 and self.adaptive:
            self._chooser.record(b, split, wall, b + STEP_WORK * float(steps.sum()), share=share if split else None)
        timing = {"wall_ms": wall, "graphs_ms": (t1 - t0) * 1e3, "samples_ms": (t2 - t1) * 1e3,
                  "steps_ms": (t3 - t2) * 1e3, "target_steps": float(steps.sum()), "parts": float(n_parts),
                  **{f"{k}_cpu_ms": v * 1e3 for k, v in cpu.items()}}
        return Prediction(trajectories=traj, mode_probs=probs, coarse=gauss, mode=mode.astype(np.int64),
                          coarse_samples=samples, steps=steps.copy(), kinematic=kinematic,
                          lane_path_samples=lane_counts, timing=timing)

    def _graphs(self, w: int, idx: np.ndarray, counts: np.ndarray, hist, nbrs, nbrs_mask, refined: np.ndarray):
        """Worker w's coarse and context graphs over targets ``idx`` (ascending ``counts``), one
        call per occupied-cell count: [(idx_g, gauss, probs, context)], seconds in each graph.
        The context graph runs only for the targets with reverse steps (``refined``, [B] bool):
        the others' context rows are zeros, or None for a group without one."""
        coarse, context, _ = self.sessions[w]
        out, tc, tx = [], 0.0, 0.0
        groups = [idx] if counts[0] == counts[-1] else np.split(idx, np.flatnonzero(counts[1:] != counts[:-1]) + 1)
        for g in groups:
            feeds, ctx_feeds = self.graph_feeds(hist[g], nbrs[g], nbrs_mask[g])
            t0 = time.perf_counter()
            gauss, probs = coarse.run(feeds, check=False)
            t1 = time.perf_counter()
            keep = refined[g]
            chi = None
            if keep.all():
                (chi,) = context.run(ctx_feeds, check=False)  # once per prediction
            elif keep.any():
                (sub,) = context.run({k: v[keep] for k, v in ctx_feeds.items()}, check=False)
                chi = np.zeros((g.size,) + sub.shape[1:], sub.dtype)
                chi[keep] = sub
            tx += time.perf_counter() - t1
            tc += t1 - t0
            out.append((g, gauss, probs, chi))
        return out, tc, tx

    def _refine(self, w: int, idx: np.ndarray, steps: np.ndarray, samples, chi, rng_seed: int, first_target: int):
        """Worker w's reverse steps for targets ``idx`` (``steps`` non-increasing): target j runs
        its own tau-step schedule in the last steps[j] of max(steps) estimator calls, so each
        call takes a prefix of the targets. -> (idx, trajectories, seconds in the estimator)."""
        n = idx.size
        est = self.estimator_one[w] if n == 1 else self.sessions[w][2]
        whole = n == samples.shape[0] and (n < 2 or bool(np.all(idx[1:] > idx[:-1])))  # every target, in order
        y, ctx, beta, eps, binds = self._buffers(w, n, samples.shape[1:], chi.shape[1:])
        np.divide(_flat(samples if whole else samples[idx]), self._scale_flat, out=_flat(y))  # y_tau, diffusion space
        np.copyto(ctx, chi if whole else chi[idx])
        te = 0.0
        if int(steps[0]) == int(steps[-1]):  # one level (the common case): every call takes all
            _, betas, a, b, c = self.schedule(int(steps[0]))
            io = binds.get(n)
            if io is None:
                # y, chi and beta bound once; each call writes eps into its buffer (IOBinding:
                # 8-12 % faster than session.run at 1-64 targets, benchmarks/scene_levers.py)
                io = binds[n] = est.bind({"y": y, "context": ctx, "beta": beta}, {"eps": eps})
            for j in range(int(steps[0])):
                beta.fill(betas[j])
                t0 = time.perf_counter()
                est.run_binding(io)
                te += time.perf_counter() - t0
                noise = None
                if c[j] != 0.0:  # target k's noise from (seed, first_target + k, stream 1 + j) alone
                    noise = self._normals(rng_seed, first_target, idx, y[0].size, 1 + j).reshape(y.shape)
                bk.reverse_step(y, eps, a[j], b[j], c[j], noise)  # y <- a_t y - b_t eps (+ c_t z), in place
            return idx, (_flat(y) * self._scale_flat).reshape(y.shape), te
        for m, level in self._plan(steps):
            for lo, hi, j, sch in level:  # each level's beta at its own step j
                beta[lo:hi] = sch[1][j]
            io = binds.get(m)
            est_m = self.estimator_one[w] if m == 1 else self.sessions[w][2]
            if io is None:  # bound once per prefix of m targets
                io = binds[m] = est_m.bind({"y": y[:m], "context": ctx[:m], "beta": beta[:m]}, {"eps": eps[:m]})
            t0 = time.perf_counter()
            est_m.run_binding(io)
            te += time.perf_counter() - t0
            for lo, hi, j, (_, _, a, b, c) in level:
                noise = None
                if c[j] != 0.0:
                    noise = self._normals(rng_seed, first_target, idx[lo:hi], y[0].size, 1 + j).reshape(y[lo:hi].shape)
                bk.reverse_step(y[lo:hi], eps[lo:hi], a[j], b[j], c[j], noise)
        return idx, (_flat(y) * self._scale_flat).reshape(y.shape), te

    def _buffers(self, w: int, n: int, y_shape: tuple, ctx_shape: tuple):
        """(y, context, beta, eps, {prefix: IOBinding}) of worker w's sessions for n targets:
        kept per thread for small n (a binding costs ~50 us, a call at one target ~2 ms),
        fresh otherwise."""
        key = (w, n)
        cache = getattr(self._local, "buffers", None)
        if cache is None:
            cache = self._local.buffers = {}
        got = cache.get(key)
        if got is None:
            got = (np.empty((n,) + y_shape, np.float32), np.empty((n,) + ctx_shape, np.float32),
                   np.empty(n, np.float32), np.empty((n,) + y_shape, np.float32), {})
            if n <= KEEP_BUFFERS_UP_TO:
                cache[key] = got
        return got

    def _plan(self, steps: np.ndarray) -> list:
        """The estimator calls of targets with non-increasing ``steps``: [(m, [(lo, hi, j,
        schedule)])] per call, m the prefix of targets it takes, (lo, hi) each level's targets
        (one steps value) and j their step in its schedule; a level of s steps runs in the
        last s of max(steps) calls."""
        n, smax = steps.size, int(steps[0])
        if int(steps[-1]) == smax:  # one level (the common case)
            sch = self.schedule(smax)
            return [(n, [(0, n, i, sch)]) for i in range(smax)]
        edges = np.flatnonzero(steps[1:] != steps[:-1]) + 1
        lows = [0, *edges.tolist()]
        highs = [*edges.tolist(), n]
        levels = [(int(steps[lo]), lo, hi, self.schedule(int(steps[lo]))) for lo, hi in zip(lows, highs)]
        plan = []
        for i in range(smax):
            active = [(lo, hi, i - (smax - s), sch) for s, lo, hi, sch in levels if s >= smax - i]
            plan.append((active[-1][1], active))
        return plan

    @staticmethod
    def _normals(seed: int, first_target: int, idx: np.ndarray, per: int, stream: int) -> np.ndarray:
        """[len(idx), per] normals of targets first_target + idx (philox.target_normal)."""
        out = [bk.target_normal(seed, first_target + int(idx[p]), n, per, stream=stream) for p, n in runs(idx)]
        return out[0] if len(out) == 1 else np.concatenate(out)

    def predict_tracks(self, vehicle_id, t_s, x_m, y_m, lane=None, seed: int | None = None,
                       heading_rad=None, t_now: float | None = None, max_gap_s: float | None = None,
                       min_history_s: float | None = None, lane_paths=None) -> TrackPrediction:
        """Raw tracks of a scene -> predictions for every vehicle present at ``t_now`` (default:
        the latest row) with enough history, by the data pipeline's featurizer rules
        (docs/FRAMES.md) after resampling onto the model's grid (resample.py: any rate, any
        jitter; linear interpolation, gaps up to ``max_gap_s`` bridged, histories of at least
        ``min_history_s`` predicted with status "short"; defaults: the Predictor's).

        1-D arrays of equal length: seconds, metres in any planar frame (world, map or ego).
        Optional per row: ``lane`` (ids ascending to the right of travel, < 0: none) and
        ``heading_rad`` (direction of travel, radians counter-clockwise from +x, e.g. the lane
        direction from a map; NaN: none, from the vehicle's motion). The result holds the
        trajectories in each target's frame and in the caller's frame, each target's status
        and every present vehicle left out for too short a history. ``lane_paths``: {vehicle id:
        [polylines [P, 2] in the same frame]} of the lanes each vehicle can drive along (a map's
        lane centre lines ahead, every branch): where one curves, some of its samples follow them
        (lane_paths.py; vehicles not predicted are ignored); or a function (vehicle_ids [B],
        origin_xy [B, 2], forward_xy [B, 2]) -> that dict, called with the targets' frames (e.g.
        c2ftp.data.commonroad.LaneMap.for_targets: the map looked up where the frames are).
        """
        arrays = check_track_arrays(vehicle_id, t_s, x_m, y_m, lane, heading_rad)
        rule = self.resample_rule(max_gap_s, min_history_s)
        if t_now is not None and not (np.isfinite(t_now) and float(t_now) <= float(np.max(arrays["t_s"])) + 1e-6):
            raise InputError(f"t_now={t_now!r}; expected a finite time at or before the latest row "
                             f"({float(np.max(arrays['t_s'])):.3f} s)")
        r = resample_tracks(arrays["vehicle_id"], arrays["t_s"], arrays["x_m"], arrays["y_m"], arrays.get("lane"),
                            arrays.get("heading_rad"), t_now, rule)
        if r.vehicle_id.size == 0:
            t = arrays["t_s"].astype(np.float64)
            vid = arrays["vehicle_id"].astype(np.int64)
            order = np.lexsort((t, vid))
            gaps = np.diff(t[order])[vid[order][1:] == vid[order][:-1]]
            typical = f"; the rows are a median {float(np.median(gaps)):.3g} s apart" if gaps.size else ""
            raise InputError(f"no vehicle present at t = {r.t_now:.3f} s has {rule.min_history_s:g} s of history "
                             f"(gaps of at most {rule.max_gap_s:g} s){typical}; expected t_s in seconds and "
                             f"tracks reaching back from the latest time")
        return self.predict_resampled(r, with_lanes=lane is not None, with_headings=heading_rad is not None, seed=seed,
                                      lane_paths=lane_paths)

    def predict_resampled(self, r: Resampled, with_lanes: bool = True, with_headings: bool = True,
                          seed: int | None = None, steps=None, lane_paths=None) -> TrackPrediction:
        """Predictions from tracks already on the grid (resample.resample_tracks; at least one
        vehicle with enough history): what predict_tracks and ScenePredictor run. ``steps``:
        as predict's, or a function (vehicle_ids [B], origin_xy [B, 2]) -> steps [B] of the
        targets (ScenePredictor's budget, budget.py); ``lane_paths`` as predict_tracks'."""
        too_short = r.present_ids[r.status == TOO_SHORT]
        lanes = r.lane if with_lanes else None
        heads = r.heading_rad if with_headings else None
        ids, f = bk.featurize_scene(r.vehicle_id, r.t_s, r.x_m, r.y_m, lanes, self.spec, heading_rad=heads)
        if self.plausibility:
            target_lane = None
            if lanes is not None:  # each target's lane at its first row now
                last = np.flatnonzero(r.t_s == r.t_now)
                have, first = np.unique(r.vehicle_id[last], return_index=True)
                target_lane = r.lane[last[first]][np.searchsorted(have, ids)]
            check_tracks(r.vehicle_id, r.t_s, r.x_m, r.y_m, lanes, f.origin_xy, f.forward_xy, target_lane)
        if callable(steps):
            steps = steps(ids, f.origin_xy)
        if callable(lane_paths):
            lane_paths = lane_paths(ids, f.origin_xy, f.forward_xy)
        p = self.predict(f.hist, f.nbrs, f.nbrs_mask, seed=seed, steps=steps,
                         lane_paths=paths_in_frames(lane_paths, ids, f.origin_xy, f.forward_xy))
        pos = {int(v): i for i, v in enumerate(r.present_ids)}
        idx = np.array([pos[int(v)] for v in ids], dtype=np.int64)
        return TrackPrediction(vehicle_ids=ids, prediction=p, hist=f.hist, origin_xy=f.origin_xy,
                               forward_xy=f.forward_xy, status=r.status[idx].astype(str),
                               history_s=r.history_s[idx], too_short_ids=too_short, t_now=r.t_now)

    def resample_rule(self, max_gap_s=None, min_history_s=None) -> ResampleRule:
        """The grid rule of this bundle (dt_s, history steps) with the gap and short-history
        limits (None: the Predictor's ``max_gap_s`` / ``min_history_s``)."""
        return ResampleRule(dt_s=self.spec.dt_s, num_steps=self.spec.num_hist_steps,
                            max_gap_s=self.max_gap_s if max_gap_s is None else float(max_gap_s),
                            min_history_s=self.min_history_s if min_history_s is None else float(min_history_s))
