"""No padded work: the coarse and context graphs run over the targets grouped by occupied-cell
count, each group with S = its count (S = 1 without neighbours: the graphs refuse S = 0).
Each target's outputs are those it gets alone, whatever the batch; they are those of one call
over the whole batch padded to its most occupied target (1.6) bit for bit while that padding
stays under 8 slots (real scenes: NGSIM's test split holds at most 8 occupied cells); padded
to 8 or more, the graphs' reductions over the slots take another summation order (AVX2 lanes)
and the padded outputs move by up to ~1e-5. Per-target steps: each target gets what it gets
alone at its steps."""
from __future__ import annotations

import numpy as np
import pytest

from bundle_edits import PLAIN
from c2ftp_runtime import InputError, Predictor
from c2ftp_runtime import backends as bk
from c2ftp_runtime.sampling import draw_samples
from c2ftp_runtime.sideways import SidewaysMix
from c2ftp_runtime.synthetic import scene_inputs


@pytest.fixture(scope="module")
def inputs():
    h, nb, m = scene_inputs(40, seed=11)
    assert len(np.unique(m.sum(1))) >= 3 and m.sum(1).max() >= 8  # several occupied-cell counts
    return h, nb, m


@pytest.fixture(scope="module")
def sparse_inputs():
    """Targets with at most 7 occupied cells (the padded call stays under 8 slots)."""
    h, nb, m = scene_inputs(120, seed=11)
    keep = np.flatnonzero(m.sum(1) <= 7)[:24]
    assert keep.size == 24 and len(np.unique(m[keep].sum(1))) >= 3
    return h[keep], nb[keep], m[keep]


@pytest.fixture(scope="module", params=[1, 2])
def predictor(request):
    # the graphs' loop against padded_reference: the sideways rule (random walks move sideways) off
    return Predictor(PLAIN, steps=3, k=5, threads=request.param, max_batch=24, adaptive=False,
                     sideways_mix=SidewaysMix.off())


def padded_reference(p, h, nb, m, seed, first=0):
    """The 1.6 computation: one call of each graph over the padded batch, then tau steps."""
    feeds, ctx_feeds = p.graph_feeds(h, nb, m)
    gauss, probs = p.coarse.run(feeds, check=False)
    (chi,) = p.context.run(ctx_feeds, check=False)
    samples = draw_samples(gauss, probs, p.k, p.placement, p.noise, seed, first, backend=bk)
    y = samples / p.scale
    _, beta, a, b, c = p.schedule(p.steps)
    for i in range(len(beta)):
        (eps,) = p.estimator.run({"y": y, "context": chi, "beta": np.full(len(h), beta[i], np.float32)}, check=False)
        bk.reverse_step(y, eps, a[i], b[i], c[i], None)
    y *= p.scale
    return gauss, probs, samples, y


@pytest.mark.parametrize("b", [1, 7, 24])
def test_grouped_graphs_give_the_padded_outputs_bit_for_bit(predictor, sparse_inputs, b):
    h, nb, m = (x[:b] for x in sparse_inputs)
    gauss, probs, samples, traj = padded_reference(predictor, h, nb, m, seed=4)
    out = predictor.predict(h, nb, m, seed=4)
    assert np.array_equal(out.coarse, gauss) and np.array_equal(out.mode_probs, probs)
    assert np.array_equal(out.coarse_samples, samples) and np.array_equal(out.trajectories, traj)
    assert out.steps.tolist() == [predictor.steps] * b


def test_each_target_gets_its_own_outputs_whatever_the_batch(predictor, inputs):
    h, nb, m = inputs
    out = predictor.predict(h, nb, m, seed=2)
    for i in range(0, 40, 3):
        alone = predictor.predict(h[i:i + 1], nb[i:i + 1], m[i:i + 1], seed=2, first_target=i)
        for f in ("coarse", "mode_probs", "coarse_samples", "trajectories"):
            assert np.array_equal(getattr(alone, f)[0], getattr(out, f)[i]), (i, f)


def test_no_empty_slot_is_encoded(inputs, monkeypatch):
    p = Predictor(PLAIN, steps=1, k=2, threads=2, adaptive=False)
    seen = []
    for ss in p.sessions:
        for s in ss[:2]:
            run = s.run
            monkeypatch.setattr(s, "run", lambda feeds, check=True, _run=run: (seen.append(feeds), _run(feeds, check))[1])
    h, nb, m = inputs
    p.predict(h, nb, m)
    assert seen and all(f["slot_mask"].all() or f["slot_mask"].shape[1] == 1 and not f["slot_mask"].any()
                        for f in seen)
    slots = sum(f["slot_mask"].size for f in seen if "slot_cell" in f)
    assert slots == int(np.maximum(m.sum(1), 1).sum())  # one coarse call per target's group


def test_per_target_steps_are_each_targets_own(predictor, inputs):
    h, nb, m = (x[:30] for x in inputs)  # > max_batch: two chunks
    steps = np.array([3, 0, 1, 2, 3, 5] * 5)
    out = predictor.predict(h, nb, m, seed=9, steps=steps)
    assert out.steps.tolist() == steps.tolist()
    assert np.array_equal(out.trajectories[steps == 0], out.coarse_samples[steps == 0])
    for i in (0, 1, 2, 3, 5, 29):
        alone = predictor.predict(h[i:i + 1], nb[i:i + 1], m[i:i + 1], seed=9, first_target=i, steps=int(steps[i]))
        assert np.array_equal(alone.trajectories[0], out.trajectories[i]), i
    mixed = np.array([4, 1, 2, 2, 1, 3] * 5)  # none at 0: every target refined, out of order
    out = predictor.predict(h, nb, m, seed=9, steps=mixed)
    for i in (0, 1, 2, 5, 28):
        alone = predictor.predict(h[i:i + 1], nb[i:i + 1], m[i:i + 1], seed=9, first_target=i, steps=int(mixed[i]))
        assert np.array_equal(alone.trajectories[0], out.trajectories[i]), i
    uniform = predictor.predict(h, nb, m, seed=9, steps=3)
    assert np.array_equal(uniform.trajectories, predictor.predict(h, nb, m, seed=9).trajectories)


def test_the_context_graph_runs_only_for_targets_with_reverse_steps(inputs, monkeypatch):
    """Targets at tau = 0 (their coarse samples: a scene budget's lowest tier) never read the
    denoiser context, so the context graph does not run for them (rows counted on 2 workers)."""
    p = Predictor(PLAIN, steps=2, k=4, threads=2, adaptive=False, sideways_mix=SidewaysMix.off())
    rows = []
    for ss in p.sessions:
        run = ss[1].run
        monkeypatch.setattr(ss[1], "run", lambda feeds, check=True, _run=run: (rows.append(len(feeds["hist"])),
                                                                              _run(feeds, check))[1])
    h, nb, m = inputs
    b = h.shape[0]
    p.predict(h, nb, m, steps=0)
    assert rows == []
    steps = np.arange(b) % 3  # a third at 0
    out = p.predict(h, nb, m, steps=steps, seed=5)
    assert sum(rows) == int((steps > 0).sum())
    np.testing.assert_array_equal(out.trajectories[steps == 0], out.coarse_samples[steps == 0])
    rows.clear()
    p.predict(h, nb, m)
    assert sum(rows) == b


def test_a_call_reports_its_phases(predictor, inputs):
    out = predictor.predict(*(x[:20] for x in inputs), steps=2)
    t = out.timing
    assert t["wall_ms"] >= t["graphs_ms"] > 0 and t["steps_ms"] > 0 and t["target_steps"] == 40
    assert t["coarse_cpu_ms"] > 0 and t["context_cpu_ms"] > 0 and t["estimator_cpu_ms"] > 0


@pytest.mark.parametrize("steps", [-1, 101, 2.5, np.array([1, 2]), np.array([1.0, 2.0, 3.0])])
def test_bad_steps_are_refused(predictor, inputs, steps):
    with pytest.raises(InputError, match="steps"):
        predictor.predict(*(x[:3] for x in inputs), steps=steps)
