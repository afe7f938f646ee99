"""The diffusion schedule against its closed forms and hand computations (numpy only: a
runtime-only install runs it)."""
from __future__ import annotations

import math

import numpy as np
import pytest

from c2ftp_runtime import InputError
from c2ftp_runtime.scheduler import Scheduler, linear_betas


def test_schedule_tables_closed_forms():
    s = Scheduler(linear_betas(100, 1e-4, 5e-2))
    t = np.arange(100)
    assert np.allclose(s.betas, 1e-4 + t * (5e-2 - 1e-4) / 99)
    ab = np.array([np.prod([1 - (1e-4 + i * (5e-2 - 1e-4) / 99) for i in range(k + 1)]) for k in t])
    assert np.allclose(s.alpha_bars, ab, rtol=1e-12)
    assert s.timesteps(3).tolist() == [2, 1, 0]
    tab = s.table(10)
    assert tab["t"] == list(range(9, -1, -1)) and len(tab["beta"]) == 10
    # a_t, b_t of step t = 4 by hand
    alpha = 1 - s.betas[4]
    assert tab["a"][5] == pytest.approx(1 / math.sqrt(alpha), rel=1e-12)
    assert tab["b"][5] == pytest.approx((1 - alpha) / (math.sqrt(1 - ab[4]) * math.sqrt(alpha)), rel=1e-12)
    assert tab["c"] == [0.0] * 10


def test_one_reverse_step_by_hand():
    s = Scheduler(np.array([0.1, 0.2, 0.3]))
    y, eps = np.array([1.0, -2.0]), np.array([0.5, 0.25])
    alpha, ab = 1 - 0.3, (0.9 * 0.8 * 0.7)
    want = (y - (1 - alpha) / math.sqrt(1 - ab) * eps) / math.sqrt(alpha)
    assert np.allclose(s.step(eps, 2, y.copy()), want, rtol=1e-12)
    with pytest.raises(InputError, match="tau"):
        s.timesteps(4)


def test_eta_step_by_hand_and_needs_noise():
    s = Scheduler(np.array([0.1, 0.2, 0.3]), eta=0.5)
    y, eps, z = np.array([1.0, -2.0]), np.array([0.5, 0.25]), np.array([0.3, -1.1])
    alpha, ab = 1 - 0.2, 0.9 * 0.8
    want = (y - (1 - alpha) / math.sqrt(1 - ab) * eps) / math.sqrt(alpha) + 0.5 * math.sqrt(0.2) * z
    assert np.allclose(s.step(eps, 1, y.copy(), noise=z), want, rtol=1e-12)
    assert s.table(2)["c"] == pytest.approx([0.5 * math.sqrt(0.2), 0.5 * math.sqrt(0.1)])
    with pytest.raises(InputError, match="needs noise"):
        s.step(eps, 1, y.copy())


def test_forward_process_by_hand():
    s = Scheduler(np.array([0.1, 0.2]))
    y0, eps = np.array([[2.0, -1.0]]), np.array([[0.5, 0.5]])
    ab = 0.9 * 0.8
    assert np.allclose(s.add_noise(y0, eps, np.array([1])), math.sqrt(ab) * y0 + math.sqrt(1 - ab) * eps)


@pytest.mark.parametrize("betas", [[], [0.0, 0.1], [0.5, 1.0], [[0.1, 0.2]]])
def test_bad_beta_tables_refused(betas):
    with pytest.raises(InputError, match="0 < beta < 1"):
        Scheduler(np.array(betas, dtype=float))


def test_step_in_place_and_a_mismatched_estimate_named():
    """``out=y`` updates y itself (the Predictor's loop reuses one buffer), in y's float32;
    an estimate of another shape is refused with both shapes named."""
    s = Scheduler(np.array([0.1, 0.2, 0.3]))
    y = np.array([[1.0, -2.0]], np.float32)
    eps = np.array([[0.5, 0.25]], np.float32)
    want = s.step(eps, 2, y.copy())
    got = s.step(eps, 2, y, out=y)
    assert got is y and y.dtype == np.float32
    np.testing.assert_array_equal(y, want)
    with pytest.raises(InputError, match=r"eps shape \(2,\) != y shape \(1, 2\)"):
        s.step(eps[0], 2, y)
