"""Samples along the heading for a history that moves sideways (sideways.py, domain.moves_sideways):
histories built with a known last second, rollouts whose endpoints are v t + a t^2 / 2 along +y,
and the shipped bundle's other targets left bit for bit. Torch-free."""
from __future__ import annotations

import numpy as np
import pytest

from c2ftp_runtime import DEFAULT_BUNDLE, InputError, Predictor, SidewaysMix
from c2ftp_runtime.domain import SIDEWAYS_MIN_M, SIDEWAYS_MIN_OFF_RAD, domain_flags, moves_sideways
from c2ftp_runtime.sideways import mix_sideways
from c2ftp_runtime.synthetic import scene_inputs
from c2ftp_runtime.turns import TurnMix, mix_in

DT = 0.2
T_F = 25


def last_second(dx, dy, before=(0.0, 0.0)):
    """A [16, 2] history ending at the origin whose last second (5 steps) moves (dx, dy) evenly,
    and the second before it ``before`` (m per second), steps before that standing."""
    steps = np.zeros((15, 2))
    steps[-5:] = np.array([dx, dy]) / 5
    steps[-10:-5] = np.array(before) / 5
    h = np.concatenate([np.zeros((1, 2)), np.cumsum(steps, 0)])
    return h - h[-1]


def test_sideways_by_construction():
    t = np.tan(SIDEWAYS_MIN_OFF_RAD)
    hist = np.stack([last_second(1.5, 0.0),  # a standing car's centre jumping 1.5 m aside
                     last_second(-1.0, -0.4),  # across, drifting backwards
                     last_second(1.0, 10.0),  # a lane change at 10 m/s: 6 degrees off
                     last_second(0.45, 0.0),  # sideways, but shorter than SIDEWAYS_MIN_M
                     last_second(t * 0.5 * 0.999, 0.5),  # just inside the angle
                     last_second(t * 0.5 * 1.001, 0.5),  # just beyond it
                     last_second(0.0, 0.0),  # at rest
                     last_second(0.2, -1.5),  # reversing slowly along its heading
                     last_second(2 * np.sin(np.radians(50)), 2 * np.cos(np.radians(50)))])  # 50 degrees off
    assert SIDEWAYS_MIN_M == 0.5 and SIDEWAYS_MIN_OFF_RAD == pytest.approx(np.radians(60))
    want = [True, True, False, False, False, True, False, False, False]
    assert moves_sideways(hist, DT).tolist() == want
    f = domain_flags(hist, DT)
    assert f["sideways"].tolist() == want
    assert f["any"][[0, 1, 5]].all() and not f["any"][[2, 3, 4, 6, 7, 8]].any()


def test_rollouts_along_the_heading_from_the_speed_along_it():
    hist = np.stack([last_second(1.0, 0.3), last_second(0.0, 8.0), last_second(-1.2, -0.5)])
    model = np.random.default_rng(0).normal(size=(3, 20, T_F, 2)).astype(np.float32)
    kin0 = np.zeros(3, np.int64)
    mix = SidewaysMix(accels_mps2=(0.0, 1.0, 2.0))
    out, kin = mix_sideways(model, model, hist, mix, DT, kin0)
    assert kin.tolist() == [3, 0, 3] and kin0.tolist() == [0, 0, 0]
    np.testing.assert_array_equal(out[1], model[1])  # straight ahead: the model's
    np.testing.assert_array_equal(out[:, :17], model[:, :17])
    t = DT * np.arange(1, T_F + 1)
    for j, a in enumerate((0.0, 1.0, 2.0)):
        # target 0 moves 0.3 m/s along +y: y = 0.3 t + a t^2 / 2, x = 0
        np.testing.assert_allclose(out[0, 17 + j, :, 1], 0.3 * t + a * t * t / 2, atol=1e-5)
        np.testing.assert_allclose(out[0, 17 + j, :, 0], 0.0, atol=1e-6)
        # target 2 drifted backwards: its speed along +y is 0, it stands or pulls away forwards
        np.testing.assert_allclose(out[2, 17 + j, :, 1], a * t * t / 2, atol=1e-5)
    assert out[0, 17, -1, 1] == pytest.approx(1.5, abs=1e-5)  # 0.3 m/s for 5 s
    assert out[0, 19, -1, 1] == pytest.approx(1.5 + 25.0, abs=1e-4)  # + 2 m/s^2 * 25 s^2 / 2


def test_the_default_accelerations_stand_and_pull_away_on_a_share_of_k():
    assert SidewaysMix().accels_mps2 == (0.0, 0.5, 1.0, 1.4, 1.7) and SidewaysMix().share == 0.25
    hist = last_second(1.5, 0.0)[None]  # no speed along +y: each rollout ends at a 5^2 / 2
    for k, n in ((20, 5), (8, 2), (4, 1), (1, 1), (40, 5)):
        zeros = np.zeros((1, k, T_F, 2), np.float32)
        out, kin = mix_sideways(zeros, zeros, hist, SidewaysMix(), DT, np.zeros(1, np.int64))
        assert kin.tolist() == [n]
        np.testing.assert_allclose(out[0, k - n:, -1, 1], 12.5 * np.array([0.0, 0.5, 1.0, 1.4, 1.7][:n]), atol=1e-4)
        assert not out[0, :k - n].any()


def test_the_speed_along_the_heading_is_the_last_seconds():
    # 6 m/s ahead the second before, then 0.4 m/s ahead and 1.5 m aside: the rollouts start at 0.4 m/s
    hist = last_second(1.5, 0.4, before=(0.0, 6.0))[None]
    zeros = np.zeros((1, 20, T_F, 2), np.float32)
    out, _ = mix_sideways(zeros, zeros, hist, SidewaysMix(), DT, np.zeros(1, np.int64))
    np.testing.assert_allclose(out[0, 15, :, 1], 0.4 * DT * np.arange(1, T_F + 1), atol=1e-5)


def test_another_sample_rate_reads_its_own_second():
    # dt 0.1: the last 5 steps (0.5 s) go 1 m aside, the 5 before 3 m ahead: over the second the
    # motion is 18 degrees off the heading (not sideways); a 0.2 s reading of 5 steps would be
    t = np.arange(-30, 1) * 0.1
    h = np.stack([np.zeros_like(t), 6.0 * np.minimum(t, -0.5)], -1)
    h[-5:, 0] = 0.2 * np.arange(1, 6)
    h -= h[-1]
    zeros = np.zeros((1, 20, 50, 2), np.float32)
    out, kin = mix_sideways(zeros, zeros, h[None], SidewaysMix(), 0.1, np.zeros(1, np.int64))
    assert kin.tolist() == [0] and out is zeros
    assert moves_sideways(h[None], 0.2).tolist() == [True]


def test_a_turning_sideways_history_loses_its_turn_samples():
    # 3 m/s ahead, then a second 2.5 m across (moving: turns.py judges it) reads a yaw rate of ~pi/2 per second
    hist = np.stack([last_second(2.5, 0.0, before=(0.0, 3.0)), last_second(0.0, 3.0, before=(0.0, 3.0))])
    model = np.random.default_rng(1).normal(size=(2, 20, T_F, 2)).astype(np.float32)
    turned, kin = mix_in(model, hist, TurnMix(min_yaw_rate_rad_s=0.05, share=0.4), DT)
    assert kin.tolist() == [8, 0] and not np.array_equal(turned[0, 12:15], model[0, 12:15])
    out, kin2 = mix_sideways(turned, model, hist, SidewaysMix(), DT, kin)
    assert kin2.tolist() == [5, 0]
    np.testing.assert_array_equal(out[0, :15], model[0, :15])  # rule 2: the model's again
    np.testing.assert_allclose(out[0, 15:, :, 0], 0.0, atol=1e-6)
    np.testing.assert_array_equal(out[1], turned[1])


def test_nothing_fires_or_the_rule_is_off():
    model = np.ones((2, 20, T_F, 2), np.float32)
    kin = np.zeros(2, np.int64)
    straight = np.stack([last_second(0.0, 5.0)] * 2)
    out, k = mix_sideways(model, model, straight, SidewaysMix(), DT, kin)
    assert out is model and k is kin
    out, k = mix_sideways(model, model, np.stack([last_second(1.5, 0.0)] * 2), SidewaysMix.off(), DT, kin)
    assert out is model and k is kin


def test_bad_settings_are_refused():
    with pytest.raises(InputError, match=r"accels_mps2 \[0.0, -1.0\].*>= 0"):
        SidewaysMix(accels_mps2=(0.0, -1.0))
    with pytest.raises(InputError, match="accels_mps2"):
        SidewaysMix(accels_mps2=(float("nan"),))
    assert SidewaysMix(share=1.0).share == 1.0  # all of K may be given to the rule
    for bad in (0.0, 1.5, float("nan")):
        with pytest.raises(InputError, match=r"share .*expected a share of K in \(0, 1\]"):
            SidewaysMix(share=bad)
    with pytest.raises(InputError, match="sideways_mix='on'; expected a SidewaysMix"):
        Predictor(DEFAULT_BUNDLE, sideways_mix="on")


def test_the_predictor_mixes_only_the_sideways_target():
    hist, nbrs, mask = scene_inputs(6, seed=4)
    steps = np.diff(hist, axis=1)
    steps[:, :, :] = [0.0, 1.6]  # every target 8 m/s straight ahead
    steps[0, -5:] = [0.3, 0.0]  # but target 0's last second jumps 1.5 m aside
    hist = np.concatenate([np.zeros((6, 1, 2)), np.cumsum(steps, 1)], 1).astype(np.float32)
    hist -= hist[:, -1:]
    assert moves_sideways(hist, DT).tolist() == [True] + [False] * 5
    on = Predictor(DEFAULT_BUNDLE, threads=1).predict(hist, nbrs, mask, seed=3)
    off = Predictor(DEFAULT_BUNDLE, threads=1, sideways_mix=SidewaysMix.off()).predict(hist, nbrs, mask,
                                                                                                 seed=3)
    np.testing.assert_array_equal(on.trajectories[1:], off.trajectories[1:])
    np.testing.assert_array_equal(on.kinematic[1:], off.kinematic[1:])
    k = on.trajectories.shape[1]
    assert on.kinematic[0] == 5
    assert off.kinematic[0] == 0  # 1.5 m/s: below the moving gate, no turn samples
    np.testing.assert_array_equal(on.trajectories[0, :k - 5], off.trajectories[0, :k - 5])
    np.testing.assert_allclose(on.trajectories[0, k - 5:, :, 0], 0.0, atol=1e-6)  # along +y, not across
    assert np.abs(off.trajectories[0, :, -1, 0]).max() > 5.0  # the model alone sends it across the road


def test_the_speed_is_read_over_the_rates_own_window():
    # dt 0.3: the window is 3 steps (0.9 s); the last 3 steps go 0.5 m aside and 0.1 m ahead each,
    # the ones before 1 m ahead: the speed along +y is 0.3 m / 0.9 s
    steps = np.tile([0.0, 1.0], (15, 1))
    steps[-3:] = [0.5, 0.1]
    h = np.concatenate([np.zeros((1, 2)), np.cumsum(steps, 0)])
    h -= h[-1]
    zeros = np.zeros((1, 20, 17, 2), np.float32)
    out, kin = mix_sideways(zeros, zeros, h[None], SidewaysMix(), 0.3, np.zeros(1, np.int64))
    assert kin.tolist() == [5]
    np.testing.assert_allclose(out[0, 15, :, 1], 0.3 / 0.9 * 0.3 * np.arange(1, 18), atol=1e-5)
