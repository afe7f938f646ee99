"""The Predictor's small worker pool: ``threads = N`` means N cores for one call.

A call's work is split into at most N parts; part 0 runs on the calling thread, parts 1..N-1
on N - 1 pool threads owned by the Predictor, each part with its own set of onnxruntime
sessions (intra-op 1 thread, inter-op 1, spinning off: an idle pool burns no CPU and slows no
other session in the process). onnxruntime and the native core release the GIL while they
compute, so the parts run concurrently. Measured on 2 cores (benchmarks/scene_levers.py, benchmarks/results/edge_calls*.json):
onnxruntime's own intra-op pool with spinning on was 1.9x slower than one thread (3.4-3.6x with
another process running), spinning off 0.80-0.86x, two Python threads over the two halves
0.51-0.55x on free cores; with the other core taken by another process a split only adds the
parts' per-call overheads, so SplitChooser splits only while that measures faster.
"""
from __future__ import annotations

import os
import threading
import time
import weakref
from concurrent.futures import ThreadPoolExecutor

import numpy as np


def usable_cores() -> int:
    """The cores this process may run on (its affinity mask), at least 1."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except (AttributeError, OSError):
        return max(1, os.cpu_count() or 1)


class Workers:
    """Runs up to ``n`` parts of a call at once: part 0 on the caller's thread, the rest on
    ``n - 1`` threads started on first use. Safe to use from several threads at once (their
    parts queue; a part never waits on another part)."""

    def __init__(self, n: int):
        self.n = int(n)
        self._ex: ThreadPoolExecutor | None = None
        self._lock = threading.Lock()

    def _executor(self) -> ThreadPoolExecutor:
        with self._lock:
            if self._ex is None:
                self._ex = ThreadPoolExecutor(max_workers=self.n - 1, thread_name_prefix="c2ftp-part")
                weakref.finalize(self, self._ex.shutdown, wait=False)
            return self._ex

    def map(self, fn, items: list) -> list:
        """[fn(0, items[0]), fn(1, items[1]), ...] with fn(w, .) of part w on worker w
        (len(items) <= n); the first exception of a part is raised after every part ended."""
        return self.map_timed(fn, items)[0]

    def map_timed(self, fn, items: list) -> tuple[list, float]:
        """``map``, and the least share of a core any part got while it ran (its thread's CPU
        time / its wall time; ~1 on free cores, ~0.5 where two parts share one): 1.0 for one part."""
        if len(items) > self.n:
            raise ValueError(f"{len(items)} parts for {self.n} workers")
        if len(items) == 1:
            return [fn(0, items[0])], 1.0

        def timed(w, it):
            c0, t0 = time.thread_time(), time.perf_counter()
            out = fn(w, it)
            return out, (time.thread_time() - c0) / max(time.perf_counter() - t0, 1e-9)

        ex = self._executor()
        futs = [ex.submit(timed, w, it) for w, it in enumerate(items[1:], 1)]
        try:
            first = timed(0, items[0])
        finally:
            done = [f.exception() for f in futs]  # waits for every part
        for e in done:
            if e is not None:
                raise e
        got = [first] + [f.result() for f in futs]
        return [r for r, _ in got], min(share for _, share in got)

    def close(self) -> None:
        with self._lock:
            if self._ex is not None:
                self._ex.shutdown(wait=True)
                self._ex = None


def split_even(n: int, parts: int) -> list[tuple[int, int]]:
    """[(start, stop)] of ``parts`` contiguous ranges covering 0..n, sizes differing by <= 1."""
    edges = [round(i * n / parts) for i in range(parts + 1)]
    return [(a, z) for a, z in zip(edges[:-1], edges[1:]) if z > a]


def split_weighted(weights: np.ndarray, parts: int) -> list[tuple[int, int]]:
    """[(start, stop)] of at most ``parts`` contiguous, non-empty ranges of a sequence whose
    sums of ``weights`` are as equal as cutting at cumulative multiples of total / parts makes them."""
    w = np.asarray(weights, dtype=np.float64)
    n = w.size
    if parts <= 1 or n <= 1:
        return [(0, n)]
    cum = np.cumsum(w)
    cuts = np.searchsorted(cum, cum[-1] * np.arange(1, parts) / parts, side="left") + 1
    edges = sorted({0, n, *np.clip(cuts, 1, n - 1).tolist()})
    return [(a, z) for a, z in zip(edges[:-1], edges[1:]) if z > a]


def runs(idx: np.ndarray) -> list[tuple[int, int]]:
    """[(pos, length)] of the maximal runs of consecutive integers in ``idx``."""
    if idx.size == 0:
        return []
    breaks = np.flatnonzero(np.diff(idx) != 1) + 1
    starts = np.concatenate([[0], breaks])
    ends = np.concatenate([breaks, [idx.size]])
    return list(zip(starts.tolist(), (ends - starts).tolist()))


class SplitChooser:
    """Whether to split a call, by measurement: per size class (targets rounded down to a
    power of two) it keeps the recent wall ms per unit of work of split and unsplit calls (an
    exponential average) and splits when that was faster by ``margin`` (5 %), trying the other
    way once first (split first; the whole way once a split part waited for a core, below) and
    then again after ``probe`` calls of the class, the interval doubling
    (up to ``max_probe``) while the choice holds and back to ``probe`` when it changes. A probe
    is one slow call of the class (in a 10 Hz replay of a dense scene, a fixed probe every 16th
    tick made p99 1.5 x p50 on two threads). The current way's cost is measured at every call,
    so a choice that gets slower (another process takes a core) flips without a probe. On a
    machine whose other cores are busy, splitting only adds the parts' per-call overheads and
    hand-offs; there it stops. While splitting is the choice and the class's last split call
    gave every part at least ``free_share`` of a core (Workers.map_timed: no part waited for one),
    a due probe is skipped: what a probe would find out, that a core is taken, shows in the
    parts' share without one (measured on 2 cores: 0.96-1.00 free, 0.42-0.51 with a busy
    process). The outputs are the same either way (bit for bit)."""

    def __init__(self, probe: int = 16, alpha: float = 0.15, margin: float = 0.05, max_probe: int = 512,
                 free_share: float = 0.8):
        self.probe, self.alpha, self.margin = int(probe), float(alpha), float(margin)
        self.max_probe = max(int(max_probe), self.probe)
        self.free_share = float(free_share)
        self._cost: dict = {}  # (class, split) -> ms per target
        self._share: dict = {}  # class -> the last split call's least share of a core of its parts
        self._count: dict = {}  # class -> calls
        self._plan: dict = {}  # class -> (the choice, the call to probe at, the interval)
        self._lock = threading.Lock()

    @staticmethod
    def size_class(b: int) -> int:
        return int(b).bit_length()

    def split(self, b: int) -> bool:
        c = self.size_class(b)
        with self._lock:
            k = self._count[c] = self._count.get(c, 0) + 1
            on, off = self._cost.get((c, True)), self._cost.get((c, False))
            if on is None:
                return True  # split first
            if off is None:  # the whole way once, unless the split's parts each had their core
                return self._share.get(c, 0.0) >= self.free_share
            best = on <= off * (1.0 - self.margin)
            choice, at, every = self._plan.get(c, (None, 0, self.probe))
            if choice != best:  # the choice changed (or was first made): probe after the shortest interval
                choice, at, every = best, k + self.probe, self.probe
            probe = k >= at
            if probe and best and self._share.get(c, 0.0) >= self.free_share:
                probe, at = False, k + every  # every part had its core: nothing for a probe to find
            elif probe:
                every = min(2 * every, self.max_probe)
                at = k + every
            self._plan[c] = (choice, at, every)
        return (not best) if probe else best

    def record(self, b: int, split: bool, wall_ms: float, work: float | None = None,
               share: float | None = None) -> None:
        """One call of b targets, split or not, in wall_ms; ``work``: its work in target units
        (default b), so that calls given different steps compare (a scene budget grants more
        steps after faster ticks, which made the faster way look slower per target); ``share``:
        a split call's least share of a core of its parts (Workers.map_timed; None: unknown)."""
        key = (self.size_class(b), bool(split))
        v = wall_ms / max(1e-9, float(b if work is None else work))
        with self._lock:
            old = self._cost.get(key)
            self._cost[key] = v if old is None else old + self.alpha * (v - old)
            if split:
                self._share[key[0]] = 0.0 if share is None else float(share)

    def state(self) -> dict:
        with self._lock:
            return {f"{2 ** (c - 1)}+ {'split' if s else 'whole'}": v for (c, s), v in sorted(self._cost.items())}
