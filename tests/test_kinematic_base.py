"""The coarse decoder's CTRA base (c2ftp_runtime.kinematics.ctra_base, rules (1)-(4)) and its torch
twin inside the graph (c2ftp/modules/kinematic_base.py): constant velocity on a straight road, a
known circle continued on it, the two alike, and the ONNX graph alike."""
from __future__ import annotations

import numpy as np
import pytest
import torch

from c2ftp.modules.coarse import constant_velocity
from c2ftp.modules.kinematic_base import ctra_base as ctra_torch
from c2ftp_runtime.kinematics import BASE_MAX_YAW_RATE_RAD_S, ctra_base

DT = 0.2


def circle(v, R, n=16, left=True):
    th = (np.arange(n) - (n - 1)) * v * DT / R
    return np.stack([(R * np.cos(th) - R) * (1 if left else -1), R * np.sin(th)], -1)


def test_a_straight_road_at_constant_speed_is_constant_velocity():
    h = np.stack([np.full(16, 0.3), np.arange(-15, 1) * 2.4], -1)[None] + [0.0, 0.0]
    cv = constant_velocity(torch.from_numpy(h), 25).numpy()
    assert np.allclose(ctra_base(h, 25, DT), cv, atol=1e-9)
    assert np.allclose(ctra_torch(torch.from_numpy(h), 25, DT).numpy(), cv, atol=1e-9)


@pytest.mark.parametrize("left", [True, False])
def test_a_circle_is_continued_on_itself_at_its_speed(left):
    v, R = 10.0, 60.0
    h = circle(v, R, left=left)[None]
    base = ctra_base(h, 25, DT)[0]
    centre = np.array([-R if left else R, 0.0])
    assert np.allclose(np.linalg.norm(base - centre, axis=-1), R, atol=1e-6)
    t = np.arange(1, 26) * v * DT / R  # the same circle 1..25 steps further on
    ahead = np.stack([(R * np.cos(t) - R) * (1 if left else -1), R * np.sin(t)], -1)
    assert np.allclose(base, ahead, atol=1e-6)
    assert np.allclose(ctra_torch(torch.from_numpy(h), 25, DT).numpy()[0], base, atol=1e-6)


def test_the_twins_agree_on_real_like_histories_and_the_clips_hold():
    rng = np.random.default_rng(0)
    v = rng.uniform(0, 25, size=(64, 1))
    yaw = rng.uniform(-1.0, 1.0, size=(64, 1))  # beyond the clip for some
    acc = rng.uniform(-5, 3, size=(64, 1))
    t = (np.arange(16) - 15) * DT
    s = v * t + 0.5 * acc * t * t
    th = np.pi / 2 + yaw * t
    h = np.stack([np.cumsum(np.gradient(s, axis=1) * np.cos(th), 1), np.cumsum(np.gradient(s, axis=1) * np.sin(th), 1)], -1)
    h = h - h[:, -1:] + rng.normal(scale=0.05, size=h.shape) * (rng.random((64, 1, 1)) < 0.3)
    a = ctra_base(h, 25, DT)
    b = ctra_torch(torch.from_numpy(h), 25, DT).numpy()
    assert np.all(np.isfinite(a)) and np.allclose(a, b, atol=1e-6)
    a0 = ctra_base(h, 25, DT, accel=False)  # ctrv: the same turn, no acceleration
    assert np.allclose(a0, ctra_torch(torch.from_numpy(h), 25, DT, accel=False).numpy(), atol=1e-6)
    spacing = np.linalg.norm(np.diff(a0, axis=1), axis=-1)
    assert np.allclose(spacing, spacing[:, :1], atol=1e-9) and not np.allclose(a, a0)  # constant speed
    standing = np.zeros((1, 16, 2))
    assert np.array_equal(ctra_base(standing, 25, DT), np.zeros((1, 25, 2)))
    assert np.array_equal(ctra_torch(torch.zeros(1, 16, 2), 25, DT).numpy(), np.zeros((1, 25, 2)))
    hard = circle(10.0, 12.5)[None]  # 0.8 rad/s: clipped to the largest yaw rate drivers keep
    chords = np.diff(ctra_base(hard, 25, DT)[0], axis=0)
    turn = np.diff(np.unwrap(np.arctan2(chords[:, 1], chords[:, 0])))
    assert np.allclose(turn, BASE_MAX_YAW_RATE_RAD_S * DT, atol=1e-9)


def test_the_exported_graph_computes_the_base(tmp_path):
    import onnxruntime as ort

    class Base(torch.nn.Module):
        def forward(self, hist):
            return ctra_torch(hist, 25, DT, accel=False, yaw_deadzone_rad_s=0.08)
    standing = np.zeros((16, 2))  # zero chords: ONNX's atan2 is nan at 0 / 0 unless the twin avoids it
    parked = np.stack([np.zeros(16), np.minimum(np.arange(-15, 1) * 2.0, -4.0)], -1)  # stopped 2 steps ago
    h = torch.from_numpy(np.stack([circle(8.0, 30.0), circle(12.0, 80.0, left=False),
                                   np.stack([np.zeros(16), np.arange(-15, 1) * 2.0], -1), standing,
                                   parked]).astype(np.float32))
    path = tmp_path / "b.onnx"
    torch.onnx.export(Base(), (h,), str(path), input_names=["hist"], output_names=["base"], opset_version=17,
                      dynamo=False, dynamic_axes={"hist": {0: "B"}, "base": {0: "B"}})
    got = ort.InferenceSession(str(path), providers=["CPUExecutionProvider"]).run(None, {"hist": h.numpy()})[0]
    assert np.all(np.isfinite(got)) and np.allclose(got, Base()(h).numpy(), atol=1e-4)
    assert np.allclose(got[3:], h.numpy()[3:, -1:], atol=1e-6)  # a standing car stays where it is


def test_the_yaw_dead_zone_keeps_heading_noise_straight_and_shrinks_a_turn_continuously():
    """Rule (3b): a circle at omega = v / R keeps turning at omega - deadzone per second (the
    base's own chord turn, measured), a yaw rate inside the zone gives constant velocity
    exactly, and the base moves continuously as the yaw rate crosses the zone's edge; the torch
    twin agrees."""
    v, R, dz = 10.0, 50.0, 0.08  # omega 0.2 rad/s
    h = circle(v, R)[None]
    base = ctra_base(h, 25, DT, accel=False, yaw_deadzone_rad_s=dz)[0]
    chords = np.diff(np.concatenate([h[0, -1:], base]), axis=0)
    turn = np.diff(np.unwrap(np.arctan2(chords[:, 1], chords[:, 0])))
    assert np.allclose(turn, (v / R - dz) * DT, atol=1e-9)
    assert np.allclose(ctra_torch(torch.from_numpy(h), 25, DT, accel=False, yaw_deadzone_rad_s=dz).numpy()[0], base,
                       atol=1e-6)
    gentle = circle(v, v / 0.05)[None]  # 0.05 rad/s, inside the zone
    cv = constant_velocity(torch.from_numpy(gentle), 25).numpy()
    assert np.allclose(ctra_base(gentle, 25, DT, accel=False, yaw_deadzone_rad_s=dz), cv, atol=1e-9)
    assert not np.allclose(ctra_base(gentle, 25, DT, accel=False), cv, atol=1e-3)
    ends = [ctra_base(circle(v, v / w)[None], 25, DT, accel=False, yaw_deadzone_rad_s=dz)[0, -1]
            for w in (dz - 1e-4, dz + 1e-4)]
    # no jump at the zone's edge: centimetres for 2e-4 rad/s of yaw rate (a hard gate would move the
    # 5 s endpoint v dz t^2 / 2 = 10 m)
    assert np.linalg.norm(ends[0] - ends[1]) < 0.05
