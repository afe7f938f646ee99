"""threads = N: a call split into contiguous parts run at once on N sets of one-thread sessions
(parallel.py). The outputs are those of threads = 1, bit for bit, at any batch size (1, odd,
chunked beyond max_batch), from concurrent callers too."""
from __future__ import annotations

import threading

import numpy as np
import pytest

from c2ftp_runtime import DEFAULT_BUNDLE, Predictor
from c2ftp_runtime.parallel import SplitChooser, Workers, runs, split_even, split_weighted
from c2ftp_runtime.predictor import MIN_PART_TARGETS, default_threads
from c2ftp_runtime.synthetic import scene_inputs

FIELDS = ("trajectories", "mode_probs", "coarse", "mode", "coarse_samples")


@pytest.fixture(scope="module")
def inputs():
    return scene_inputs(70, seed=3)


@pytest.fixture(scope="module")
def pair():
    return (Predictor(DEFAULT_BUNDLE, steps=3, k=6, threads=1, max_batch=40),
            Predictor(DEFAULT_BUNDLE, steps=3, k=6, threads=2, max_batch=40, adaptive=False))


def same(a, b) -> bool:
    return all(np.array_equal(getattr(a, f), getattr(b, f)) for f in FIELDS)


@pytest.mark.parametrize("b", [1, 2, 2 * MIN_PART_TARGETS - 1, 2 * MIN_PART_TARGETS + 1, 33, 70])
def test_two_threads_give_one_threads_outputs_bit_for_bit(pair, inputs, b):
    one, two = pair
    a = tuple(x[:b] for x in inputs)
    assert same(one.predict(*a, seed=5), two.predict(*a, seed=5))
    assert len(two.parts(min(b, two.max_batch))) == (2 if min(b, 40) >= 2 * MIN_PART_TARGETS else 1)


def test_each_worker_has_its_own_one_thread_sessions_without_spinning(pair):
    _, two = pair
    assert two.threads == 2 and len(two.sessions) == 2
    assert len({id(s) for ss in two.sessions for s in ss}) == 6
    for ss in two.sessions:
        for s in ss:
            o = s.sess.get_session_options()
            assert (o.intra_op_num_threads, o.inter_op_num_threads) == (1, 1)
            assert o.get_session_config_entry("session.intra_op.allow_spinning") == "0"
    assert Predictor(DEFAULT_BUNDLE, steps=1, k=2).threads == default_threads() >= 1


def test_concurrent_callers_get_their_own_outputs(pair, inputs):
    one, two = pair
    want = {b: one.predict(*(x[:b] for x in inputs), seed=b) for b in (9, 20, 37)}
    got, errors = {}, []

    def call(b):
        try:
            for _ in range(3):
                got.setdefault(b, []).append(two.predict(*(x[:b] for x in inputs), seed=b))
        except Exception as e:  # pragma: no cover - reported below
            errors.append(e)

    ts = [threading.Thread(target=call, args=(b,)) for b in want]
    for t in ts:
        t.start()
    for t in ts:
        t.join()
    assert not errors
    assert all(same(p, want[b]) for b, ps in got.items() for p in ps)


def test_a_failing_part_raises_after_every_part_ended():
    w = Workers(2)
    ended = []

    def fn(i, x):
        ended.append(i)
        if i == 1:
            raise ValueError("part 1")
        return x

    with pytest.raises(ValueError, match="part 1"):
        w.map(fn, [10, 11])
    assert sorted(ended) == [0, 1]
    assert w.map(lambda i, x: (i, x), [5, 6]) == [(0, 5), (1, 6)]
    w.close()


def test_splits_cover_the_range():
    assert split_even(5, 2) == [(0, 2), (2, 5)] or split_even(5, 2) == [(0, 3), (3, 5)]
    assert split_even(1, 3) == [(0, 1)]
    assert split_weighted(np.ones(10), 2) == [(0, 5), (5, 10)]
    assert split_weighted(np.array([9.0, 1, 1, 1]), 2) == [(0, 1), (1, 4)]
    assert split_weighted(np.ones(1), 2) == [(0, 1)]
    assert runs(np.array([0, 1, 2, 5, 6, 9])) == [(0, 3), (3, 2), (5, 1)]


def test_the_chooser_splits_while_splitting_measures_faster_and_probes_less_while_it_holds():
    """Each way once first; then the faster way, with the other tried after 4 calls, then after
    8, then every 16 (max_probe) while the choice holds: calls 7, 15, 31, 47 of the class; a
    choice that changes starts the intervals over; a size class is measured apart."""
    c = SplitChooser(probe=4, alpha=0.25, max_probe=16)
    assert c.split(40) is True  # call 1: each way once first
    c.record(40, True, 40.0)
    assert c.split(40) is False  # call 2
    c.record(40, False, 20.0)  # 0.5 ms / target whole, 1.0 split
    picks = {k: c.split(40) for k in range(3, 51)}
    assert [k for k, v in picks.items() if v] == [7, 15, 31, 47]
    assert c.split(20) is True  # another size class: measured apart
    for _ in range(20):
        c.record(40, True, 8.0)  # split now faster: 0.2 ms / target
    picks = {k: c.split(40) for k in range(51, 71)}
    assert [k for k, v in picks.items() if not v] == [55, 63]  # intervals 4, 8 again


def test_the_chooser_skips_probes_while_every_split_part_has_its_core():
    """Split chosen (faster): while the split calls' parts each got >= free_share of a core, no
    probe of the whole way; once a part had to wait for a core (share 0.5), the due probe runs."""
    c = SplitChooser(probe=4, alpha=0.25, max_probe=16)
    c.split(40)
    c.record(40, True, 8.0, share=0.97)
    c.split(40)
    c.record(40, False, 20.0)
    picks = {k: c.split(40) for k in range(3, 60)}
    assert all(picks.values())  # no probe in 57 calls
    c.record(40, True, 8.0, share=0.5)  # another process took a core
    picks = {k: c.split(40) for k in range(60, 80)}
    assert [k for k, v in picks.items() if not v] == [63, 71]  # the probes due at once, then 8 on
    c.record(40, True, 8.0)  # a split call of unknown share counts as contended
    assert [k for k in range(80, 100) if not c.split(40)] == [87]


def test_the_chooser_tries_the_whole_way_only_once_a_split_part_waited_for_a_core():
    c = SplitChooser(probe=4)
    assert c.split(40) is True
    c.record(40, True, 8.0, share=0.95)
    assert [c.split(40) for _ in range(30)] == [True] * 30  # never measured whole: nothing suggests it
    c.record(40, True, 16.0, share=0.5)
    assert c.split(40) is False  # now once
    c.record(40, False, 10.0)
    assert c.split(40) is True  # 0.2 ms / target split against 0.25 whole


def test_map_timed_reads_each_parts_share_of_a_core():
    """A part that sleeps uses no CPU: the call's least share is near 0; parts that compute read
    well above it; one part is 1.0 by definition."""
    import time

    def work(w, kind):
        if kind == "sleep":
            time.sleep(0.05)
        else:
            t = time.perf_counter()
            while time.perf_counter() - t < 0.05:
                pass
        return w

    wk = Workers(2)
    got, share = wk.map_timed(work, ["spin", "sleep"])
    assert got == [0, 1] and share < 0.3
    got, share = wk.map_timed(work, ["sleep", "spin"])
    assert share < 0.3
    _, share = wk.map_timed(work, ["spin", "spin"])
    assert share > 0.3
    assert wk.map_timed(work, ["sleep"]) == ([0], 1.0)
    wk.close()


def test_the_chooser_leaves_a_way_that_got_slower_without_waiting_for_a_probe():
    c = SplitChooser(probe=4, alpha=1.0)
    c.split(40)
    c.record(40, True, 40.0)
    c.split(40)
    c.record(40, False, 20.0)
    assert c.split(40) is False
    c.record(40, False, 80.0)  # the whole call got slower (another process took the core)
    assert c.split(40) is True  # the next call splits; no probe was due


def test_an_adaptive_predictor_gives_the_same_bits_either_way(pair, inputs):
    one, _ = pair
    p = Predictor(DEFAULT_BUNDLE, steps=3, k=6, threads=2, max_batch=40)
    p._chooser.free_share = 2.0  # no part ever reads as having its core: the whole way is tried too
    a = tuple(x[:33] for x in inputs)
    want = one.predict(*a, seed=1)
    parts = set()
    for _ in range(4):
        got = p.predict(*a, seed=1)
        parts.add(got.timing["parts"])
        assert same(got, want)
    assert parts == {1.0, 2.0}  # both ways tried
