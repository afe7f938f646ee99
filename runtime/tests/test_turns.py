"""Kinematic samples for turning histories (turns.py) and their manifest entry (sampling.turns,
format 1.7): a history on a known circle is continued on it, a straight or standing one is left
to the model. Torch-free."""
from __future__ import annotations

import numpy as np
import pytest

from bundle_edits import bundle_copy, edit_manifest
from c2ftp_runtime import BundleError, Predictor, load_manifest
from c2ftp_runtime.synthetic import scene_inputs
from c2ftp_runtime.turns import TurnMix, mix_in, turning

DT = 0.2


def circle_hist(v=8.0, R=40.0, left=True, n=16):
    """A target-frame history on a circle of radius R at speed v, ending at the origin heading +y
    (centre (-R, 0) turning left, (R, 0) right); the angle per step is v dt / R."""
    th = (np.arange(n) - (n - 1)) * v * DT / R  # <= 0: the past
    return np.stack([(R * np.cos(th) - R) * (1.0 if left else -1.0), R * np.sin(th)], -1)


def test_circle_helper_is_a_circle_through_the_origin():
    h = circle_hist(8.0, 40.0, left=True)
    assert np.allclose(h[-1], 0.0) and np.allclose(np.linalg.norm(h - [-40.0, 0.0], axis=-1), 40.0)
    assert h[-2, 0] < 0 + 1e-12 and h[-2, 1] < 0  # came from behind, left of it: turning left now
    r = circle_hist(8.0, 40.0, left=False)
    assert np.allclose(np.linalg.norm(r - [40.0, 0.0], axis=-1), 40.0)


def test_a_turning_history_is_continued_on_its_circle():
    R, v = 40.0, 8.0
    hist = np.stack([circle_hist(v, R, True), circle_hist(v, R, False), np.stack([np.zeros(16), np.arange(-15, 1) * 1.6], -1)])
    mix = TurnMix(min_yaw_rate_rad_s=0.05, share=0.3, accels=(0.0,), omega_scales=(1.0, 0.5))
    turns, yaw = turning(hist, mix, DT)
    assert turns.tolist() == [True, True, False]  # the straight one (8 m/s) is not turning
    assert yaw[0] == pytest.approx(v / R, rel=1e-9) and yaw[1] == pytest.approx(-v / R, rel=1e-9)
    traj = np.random.default_rng(0).normal(size=(3, 20, 25, 2)).astype(np.float32)
    out, counts = mix_in(traj, hist, mix, DT)
    assert counts.tolist() == [6, 6, 0]  # round(20 x 0.3)
    assert np.array_equal(out[:, :14], traj[:, :14]) and np.array_equal(out[2], traj[2])  # the model's kept
    for i, centre in ((0, [-R, 0.0]), (1, [R, 0.0])):
        kept = out[i, 14::2]  # pairs cycle: (a 0, x 1.0), (a 0, x 0.5), ...: every other one keeps the turn
        assert np.allclose(np.linalg.norm(kept - centre, axis=-1), R, atol=1e-3)
        step = np.linalg.norm(np.diff(kept[0], axis=0), axis=-1)
        assert np.allclose(step, 2 * R * np.sin(v * DT / (2 * R)), atol=1e-4)  # at its own speed
        eased = out[i, 15]  # half the turn rate: a wider circle, outside the kept one
        assert np.all(np.linalg.norm(eased[5:] - centre, axis=-1) > R + 0.1)
    assert np.array_equal(traj, np.random.default_rng(0).normal(size=(3, 20, 25, 2)).astype(np.float32))  # not modified


def test_standing_and_slow_targets_and_no_rule_leave_the_model_alone():
    rng = np.random.default_rng(1)
    standing = rng.normal(scale=0.05, size=(1, 16, 2))  # jitter about the origin: no motion to turn
    slow = circle_hist(1.0, 5.0, True)[None]  # 1 m/s on a tight circle: below MOVING_MPS
    traj = rng.normal(size=(2, 20, 25, 2))
    mix = TurnMix(0.01, 0.5)
    out, counts = mix_in(traj, np.concatenate([standing, slow]), mix, DT)
    assert counts.tolist() == [0, 0] and out is traj
    out, counts = mix_in(traj, circle_hist()[None].repeat(2, 0), None, DT)
    assert counts.tolist() == [0, 0] and out is traj


@pytest.mark.parametrize("bad, field", [({"min_yaw_rate_rad_s": 0.0, "share": 0.2}, "min_yaw_rate"),
                                        ({"min_yaw_rate_rad_s": 0.1, "share": 1.5}, "share"),
                                        ({"share": 0.2}, "min_yaw_rate_rad_s")])
def test_a_malformed_rule_in_the_manifest_is_refused(tmp_path, bad, field):
    b = bundle_copy(tmp_path)
    edit_manifest(b, lambda m: (m.update(format_version="1.7"), m["sampling"].update(turns=bad)))
    with pytest.raises(BundleError, match=r"sampling\.turns.*" + field):
        load_manifest(b)


def test_the_predictor_mixes_by_the_bundles_rule_and_says_how_many(tmp_path):
    plain_b = bundle_copy(tmp_path, "plain")
    mixed_b = bundle_copy(tmp_path, "mixed")
    rule = {"min_yaw_rate_rad_s": 0.05, "share": 0.25, "accels": [-1.0, 0.0], "omega_scales": [1.0, 0.5, 1.5]}
    edit_manifest(mixed_b, lambda m: (m.update(format_version="1.7"), m["sampling"].update(turns=rule)))
    assert load_manifest(mixed_b).turns == TurnMix(0.05, 0.25, (-1.0, 0.0), (1.0, 0.5, 1.5))
    hist, nbrs, mask = scene_inputs(3, seed=2)
    hist[0] = circle_hist(8.0, 40.0, True).astype(np.float32)
    hist[1:] = np.stack([np.zeros(16), np.arange(-15, 1) * 1.6], -1).astype(np.float32)  # straight at 8 m/s
    plain = Predictor(plain_b, steps=3).predict(hist, nbrs, mask)
    got = Predictor(mixed_b, steps=3).predict(hist, nbrs, mask)
    assert plain.kinematic.tolist() == [0, 0, 0]
    assert got.kinematic[0] == 5 and got.kinematic[1:].tolist() == [0, 0]
    assert np.array_equal(got.trajectories[0, :15], plain.trajectories[0, :15])
    assert np.array_equal(got.trajectories[1:], plain.trajectories[1:])
    assert not np.allclose(got.trajectories[0, 15:], plain.trajectories[0, 15:])


def test_the_rules_own_checks_name_the_bad_value():
    for kw, msg in (({"min_yaw_rate_rad_s": 0.0, "share": 0.2}, r"min_yaw_rate_rad_s 0\.0; expected a positive rad/s"),
                    ({"min_yaw_rate_rad_s": float("nan"), "share": 0.2}, r"min_yaw_rate_rad_s nan"),
                    ({"min_yaw_rate_rad_s": 0.1, "share": 0.0}, r"share 0\.0; expected a share of K in \(0, 1\]"),
                    ({"min_yaw_rate_rad_s": 0.1, "share": 0.2, "accels": ()},
                     r"accels \[\] / omega_scales \[1\.0, 0\.5, 1\.5\]; expected at least one of each"),
                    ({"min_yaw_rate_rad_s": 0.1, "share": 0.2, "omega_scales": ()},
                     r"accels \[-1\.0, 0\.0\] / omega_scales \[\]")):
        with pytest.raises(ValueError, match=msg):
            TurnMix(**kw).check("here")
    TurnMix(0.1, 1.0).check()  # all of K may be given


def test_the_rule_to_json_and_back():
    r = TurnMix(0.05, 0.25, (-2.0, 0.5), (1.0, 2.0))
    d = r.to_json()
    assert d == {"min_yaw_rate_rad_s": 0.05, "share": 0.25, "accels": [-2.0, 0.5], "omega_scales": [1.0, 2.0]}
    assert TurnMix.from_json(d) == r
    assert TurnMix.from_json({"min_yaw_rate_rad_s": 0.05, "share": 0.25}) == TurnMix(0.05, 0.25)  # defaults
    assert TurnMix.from_json({"min_yaw_rate_rad_s": 0.05, "share": 0.25, "omega_scales": [3]}).omega_scales == (3.0,)


def test_a_small_share_still_mixes_one_sample_and_counts_are_integers():
    hist = circle_hist()[None]
    traj = np.zeros((1, 2, 25, 2), np.float32)
    out, counts = mix_in(traj, hist, TurnMix(0.05, 0.1), DT)  # round(2 x 0.1) = 0 -> 1
    assert counts.tolist() == [1] and counts.dtype == np.int64
    assert out[0, 1].any() and not out[0, 0].any()  # the last sample rolled out, the first kept


def test_turning_at_another_sample_rate():
    # dt 0.1 on a circle: the yaw rate is read over 10-step seconds (v / R either way)
    v, r = 8.0, 40.0
    th = (np.arange(31) - 30) * v * 0.1 / r
    h = np.stack([r * np.cos(th) - r, r * np.sin(th)], -1)[None]
    turns, yaw = turning(h, TurnMix(0.05, 0.2), 0.1)
    assert turns.tolist() == [True] and yaw[0] == pytest.approx(v / r)
    out, counts = mix_in(np.zeros((1, 20, 50, 2), np.float32), h, TurnMix(0.05, 0.2, (0.0,), (1.0,)), 0.1)
    # the kept turn on the circle: 5 s at 8 m/s is 40 m of arc, the chord 2 R sin(1 / 2)
    assert np.linalg.norm(out[0, -1, -1]) == pytest.approx(2 * r * np.sin(0.5), rel=1e-4)
