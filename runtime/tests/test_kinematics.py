"""The CTRA state and base (kinematics.py) on histories known by construction, at sample rates
whose window is not exactly a second, with short chords, braking to rest and the frame heading.
Torch-free."""
from __future__ import annotations

import numpy as np
import pytest

from c2ftp_runtime.kinematics import ctra_base, ctra_rollout, ctra_state


def line(v, dt, n=16, angle=np.pi / 2):
    t = (np.arange(n) - (n - 1)) * dt
    return np.stack([v * t * np.cos(angle), v * t * np.sin(angle)], -1)


def test_state_at_a_rate_whose_window_is_0_9_s():
    # dt 0.3 s: the "second" is 3 steps = 0.9 s; the chord's midpoint is 0.45 s back
    hist = line(10.0, 0.3)[None]
    acc = np.array([[0.0, 2.0, -1.0]])
    om = np.array([[0.0, 0.0, 0.2]])
    speed, heading = ctra_state(hist, 0.3, acc, om)
    w = 0.9
    # straight: the chord is v w; with omega the chord of an arc, its arc length v w / sinc
    v_arc = 10.0 * w / w / np.sinc(0.2 * w / (2 * np.pi))
    assert speed[0] == pytest.approx([10.0, 10.0 + 2.0 * w / 2, v_arc - 1.0 * w / 2])
    assert heading[0] == pytest.approx([np.pi / 2, np.pi / 2, np.pi / 2 + 0.2 * w / 2])


def test_a_short_chord_reads_the_frames_heading_and_braking_stops_at_zero():
    # 0.6 m in the last second (under MIN_DIRECTION_M = 1 m), drifting along +x: heading +y;
    # exactly 1 m along +x: its own direction
    short = line(0.6, 0.2, angle=0.0)[None]
    exact = line(1.0, 0.2, angle=0.0)[None]
    acc = np.array([[0.0, -3.0]])
    om = np.zeros((1, 2))
    s, h = ctra_state(short, 0.2, acc, om)
    assert h[0] == pytest.approx([np.pi / 2, np.pi / 2])
    assert s[0] == pytest.approx([0.6, 0.0])  # 0.6 - 3 * 0.5 < 0: at rest, not backwards
    _, h1 = ctra_state(exact, 0.2, acc, om)
    assert h1[0] == pytest.approx([0.0, 0.0], abs=1e-12)
    fs, fh = ctra_state(exact, 0.2, np.zeros((1, 3)), np.full((1, 3), 0.3), heading="frame")
    assert fh.shape == (1, 3) and fh == pytest.approx(np.full((1, 3), np.pi / 2))
    assert fs[0] == pytest.approx(np.full(3, 1.0 / np.sinc(0.3 / (2 * np.pi))))
    with pytest.raises(ValueError, match="heading='map'; expected 'motion' or 'frame'"):
        ctra_state(exact, 0.2, acc, om, heading="map")


def test_rollout_braking_stops_and_stays():
    # 4 m/s braking at 2 m/s^2: stops after 2 s, 4 m on; never backwards
    out = ctra_rollout(np.array([4.0]), np.array([np.pi / 2]), np.array([[-2.0, 0.0]]), np.zeros((1, 2)), 25, 0.2)
    assert out[0, 0, -1, 1] == pytest.approx(4.0) and out[0, 0, 9, 1] == pytest.approx(4.0)
    assert np.all(np.diff(out[0, 0, :, 1]) >= -1e-12)
    assert out[0, 1, -1, 1] == pytest.approx(20.0)


def test_base_at_another_rate():
    # dt 0.1: a straight line at 7 m/s continues at 7 m/s (the motion read over 10 steps)
    hist = line(7.0, 0.1, n=31)[None]
    base = ctra_base(hist, 50, 0.1)
    np.testing.assert_allclose(base[0, :, 1], 7.0 * 0.1 * np.arange(1, 51), atol=1e-9)
    # accelerating from 4 to 6 m/s over the history's last two seconds at dt 0.1
    t = (np.arange(31) - 30) * 0.1
    y = 6.0 * t + 0.5 * 1.0 * t * t  # v(t) = 6 + t: 5 m/s at -1 s, 4 at -2 s
    h = np.stack([np.zeros_like(t), y], -1)[None]
    b = ctra_base(h, 10, 0.1)
    # the motion's acceleration: (5.5 - 4.5) / 1 s = 1 m/s^2 (the two seconds' mean speeds)
    v_last = (y[-1] - y[-2]) / 0.1
    assert b[0, -1, 1] == pytest.approx(v_last * 1.0 + 0.5 * 1.0 * 1.0, rel=1e-6)
