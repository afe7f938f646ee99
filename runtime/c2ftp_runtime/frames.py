"""Target frames: where each target's frame comes from and how points move into it.

The rule (docs/FRAMES.md), shared by the data pipeline, the runtime and the native core:

1. Origin: the target's position at the prediction time t.
2. Direction of travel ``forward`` (a unit vector in the caller's planar frame):
   (a) the row's heading when the caller gives one (the lane direction from a map);
   (b) else the target's own motion over the last ``heading_window_s`` (p(t) - p(t - 1 s)),
       when it moved at least ``min_motion_m``;
   (c) else its motion over the whole history (p(t) - p(t - 3 s)), same threshold;
   (d) else (a vehicle standing still) world +y, and the direction counts as unknown.
3. Axes: y along ``forward``, x to its right, r = (f_y, -f_x). A point p has target-frame
   coordinates x' = (p - o) . r and y' = (p - o) . f.

Headings are radians counter-clockwise from the caller's +x axis, so a road-frame recording
whose traffic drives along +y has heading pi/2 and its target frame is a pure translation.
"""
from __future__ import annotations

import numpy as np

AXIS_SNAP = 1e-12  # cos/sin below this are exact zeros: pi/2 headings give the identity rotation


def forward_from_heading(heading_rad) -> tuple[np.ndarray, np.ndarray]:
    """(f_x, f_y) [N] of headings [N] (radians from +x); NaN stays NaN (no heading)."""
    h = np.asarray(heading_rad, dtype=np.float64)
    fx, fy = np.cos(h), np.sin(h)
    fx[np.abs(fx) < AXIS_SNAP] = 0.0
    fy[np.abs(fy) < AXIS_SNAP] = 0.0
    return fx, fy


def to_frame(ox, oy, fx, fy, x, y) -> tuple[np.ndarray, np.ndarray]:
    """Caller-frame points -> target-frame (x' right of travel, y' along it). Broadcasts."""
    dx, dy = x - ox, y - oy
    return dx * fy + dy * (-fx), dx * fx + dy * fy


def from_frame(ox, oy, fx, fy, lx, ly) -> tuple[np.ndarray, np.ndarray]:
    """Target-frame points -> the caller's frame (the inverse of ``to_frame``)."""
    return ox + lx * fy + ly * fx, oy + lx * (-fx) + ly * fy


def motion_forward(x, y, row, v, s, window: int, full: int, min_motion_m: float):
    """Unit direction of travel of (vehicle v, column s) pairs from their own motion.

    ``row`` is the [V, S] row index table; every pair must be present at s - full (a full
    history). Returns (f_x, f_y, known) [P]; unknown pairs get (0, 1).
    """
    r0 = row[v, s]
    fx = np.zeros(r0.shape)
    fy = np.ones(r0.shape)
    known = np.zeros(r0.shape, dtype=bool)
    for back in (window, full):
        r1 = row[v, s - back]
        dx = x[r0] - x[r1]
        dy = y[r0] - y[r1]
        n = np.sqrt(dx * dx + dy * dy)
        use = ~known & (n >= min_motion_m)
        fx[use] = dx[use] / n[use]
        fy[use] = dy[use] / n[use]
        known |= use
    return fx, fy, known
