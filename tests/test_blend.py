"""The refinement's weight per step (c2ftp/evaluation/blend.py) and the calibrated bundle
(calibrate.write_bundle): known-by-construction samples where the loop helps late and hurts
early, so the rule's choice is known."""
from __future__ import annotations

import json

import numpy as np
import pytest

from c2ftp.evaluation import blend as bl
from c2ftp.evaluation.calibrate import write_bundle
from bundle_edits import PLAIN
from c2ftp_runtime import Predictor, load_manifest
from c2ftp_runtime.synthetic import scene_inputs

T = 25


def offsets(early: float, late: float, switch: int = 10, n: int = 4, k: int = 2):
    """Samples [n, k, T, 2] at x = early for steps 1..switch, late after (every sample alike)."""
    x = np.where(np.arange(1, T + 1) <= switch, early, late)
    out = np.zeros((n, k, T, 2))
    out[..., 0] = x
    return out


def test_ramp_is_zero_then_linear_then_flat():
    w = bl.ramp(10, 25, 0.5)
    assert w.shape == (25,) and np.all(w[:10] == 0.0)  # steps 1..10
    assert w[10] == pytest.approx(0.5 / 15) and w[24] == 0.5  # step 11: one fifteenth; step 25: full
    assert np.array_equal(bl.ramp(0, 1, 1.0), np.ones(25))
    with pytest.raises(ValueError, match="t0 < t1"):
        bl.ramp(5, 5, 1.0)
    with pytest.raises(ValueError, match=r"\[0, 1\]"):
        bl.ramp(0, 5, 1.5)


def test_ratios_by_horizon_on_known_offsets():
    fut = np.zeros((4, T, 2))
    coarse = offsets(1.0, 1.0)
    refined = offsets(2.0, 0.5)  # the loop: worse up to step 10 (2 s), better after
    r = bl.ratios([(refined, coarse)], fut, np.ones(T))
    assert r["minFDE"] == pytest.approx([2.0, 2.0, 0.5, 0.5, 0.5])  # 1 s = step 5, ..., 5 s = step 25
    # minADE at 5 s: (10 x 2 + 15 x 0.5) / 25 = 1.1 over the coarse samples' 1.0
    assert r["minADE"] == pytest.approx([2.0, 2.0, (10 * 2 + 5 * 0.5) / 15, (10 * 2 + 10 * 0.5) / 20, 1.1])
    w = bl.ramp(10, 11, 1.0)  # nothing up to step 10, all after
    r = bl.ratios([(refined, coarse)], fut, w)
    assert r["minFDE"] == pytest.approx([1.0, 1.0, 0.5, 0.5, 0.5])
    assert r["minADE"][-1] == pytest.approx((10 * 1 + 15 * 0.5) / 25)
    # seeds: the ratio of the seed means, not the mean of per-seed ratios
    other = (offsets(3.0, 3.0), offsets(3.0, 3.0))  # a seed whose loop changes nothing
    two = bl.ratios([(refined, coarse), other], fut, np.ones(T))
    assert two["minFDE"][-1] == pytest.approx((0.5 + 3.0) / (1.0 + 3.0))
    assert two["minFDE"][-1] != pytest.approx((0.5 / 1.0 + 1.0) / 2)


def test_the_rule_picks_the_strongest_safe_ramp_and_lodo_leaves_one_out():
    fut = np.zeros((4, T, 2))
    runs = {"a": [(offsets(2.0, 0.5), offsets(1.0, 1.0))],  # the loop helps after 2 s
            "b": [(offsets(2.0, 0.8, switch=15), offsets(1.0, 1.0))]}  # ... after 3 s only
    futs = {"a": fut, "b": fut}
    rep = bl.study(runs, futs)
    t0, t1, w_max = rep["chosen"]["ramp"]
    assert t0 >= 15 and w_max == 1.0  # a ramp that starts before step 15 makes b worse at 3 s
    val = rep["chosen"]["val"]
    assert max(max(r["minADE"] + r["minFDE"]) for r in val.values()) <= 1.0
    assert val["a"]["minFDE"][-1] == pytest.approx(0.5) and val["b"]["minFDE"][-1] == pytest.approx(0.8)
    # chosen on a alone, the ramp may start at step 10: b, left out, pays for it at 3 s
    assert rep["lodo"]["b"]["ramp"][0] < 15 and rep["lodo"]["b"]["held_out_val"]["minFDE"][2] > 1.0
    assert bl.choose({"x": [{"minADE": [1.0] * 5, "minFDE": [1.0] * 5},
                            {"minADE": [1.01] + [0.5] * 4, "minFDE": [0.5] * 5}]}, ["x"]) == 0  # unsafe: w = 0
    assert "| a val |" in bl.markdown(rep)


def test_a_calibrated_bundle_keeps_the_graphs_and_blends_as_chosen(tmp_path):
    w = bl.ramp(10, 25, 1.0).tolist()
    turns = {"min_yaw_rate_rad_s": 0.08, "share": 0.2, "accels": [-1.0, 0.0], "omega_scales": [1.0, 0.5, 1.5]}
    out = tmp_path / "cal"
    write_bundle(PLAIN, out, {"default_steps": 5, "refine_blend": w, "turns": turns}, {"note": 1})
    m, src = load_manifest(out), load_manifest(PLAIN)
    assert m.format_version == "1.7" and m.diffusion.default_steps == 5 and 5 in m.diffusion.schedules
    assert m.diffusion.refine_blend == tuple(w) and m.turns.share == 0.2
    assert m.provenance["calibration"] == {"note": 1} and m.graphs == src.graphs
    for f in ("coarse.onnx", "context.onnx", "estimator.onnx"):
        assert (out / f).read_bytes() == (PLAIN / f).read_bytes()
    assert "1.7" in (out / "MODEL_CARD.md").read_text()
    x = scene_inputs(4, seed=5)
    x[0][:] = np.stack([np.zeros(16), np.arange(-15, 1) * 1.6], -1)  # straight: no kinematic samples
    plain = Predictor(PLAIN, steps=5).predict(*x)
    got = Predictor(out).predict(*x)  # its default tau: 5
    assert got.steps.tolist() == [5] * 4 and got.kinematic.tolist() == [0] * 4
    want = plain.coarse_samples + np.float32(w)[None, None, :, None] * (plain.trajectories - plain.coarse_samples)
    assert np.allclose(got.trajectories, want, atol=1e-6)
    assert np.array_equal(got.trajectories[:, :, :10], plain.coarse_samples[:, :, :10])  # the first 2 s: coarse
    json.dumps(m.to_json())


def test_calibrate_refuses_a_call_without_val_splits_or_a_report(capsys, tmp_path):
    from c2ftp.cli import main
    assert main(["calibrate", "--bundle", str(PLAIN)]) == 2
    assert "--val (one per domain) and --json are needed, or --settings-from REPORT" in capsys.readouterr().err
    rep = tmp_path / "r.json"
    rep.write_text(json.dumps({"steps": 5, "seeds": [0], "settings": {"default_steps": 5, "refine_blend": [1.0] * 25,
                                                                       "turns": None},
                               "blend": {"n": {"a": 1}, "seeds": 1, "chosen": {"ramp": [0, 1, 1.0], "val": {
                                   "a": {"minADE": [1.0] * 5, "minFDE": [1.0] * 5}}},
                                         "lodo": {}}, "turns": {"chosen": None}}))
    out = tmp_path / "b"
    assert main(["calibrate", "--bundle", str(PLAIN), "--settings-from", str(rep), "--out", str(out)]) == 0
    m = load_manifest(out)
    assert m.diffusion.default_steps == 5 and m.turns is None and m.metrics == {}  # the source's metrics not carried
    assert load_manifest(PLAIN).metrics  # (which it has)
