"""Samples along the heading for a target whose history moves sideways (domain.moves_sideways):
a car moves along its heading, so a last second across it is a track's position jump (NGSIM
US-101 test: standing cars whose track moves 0.5-2 m across the road in a second) or a wrong
heading. The model never saw such a history (no training window, domain.py) and extrapolates
it: 1.8 sent those NGSIM cars ~20 m across the road in 5 s (docs/RESULTS.md, "Turning").

The rule (``mix_sideways``, applied by the Predictor after turns.py, before lane_paths.py):

1. A target fires when ``domain.moves_sideways`` marks its history.
2. Its motion is not trusted: turns.py's rollouts of its yaw rate are taken back (those places
   hold the model's samples again).
3. Its last ``n = min(len(accels_mps2), round(K * share))`` samples (at least 1; at K = 20, 5)
   become rollouts along the frame's +y
   (the heading the frame was built from) from its speed along +y now (the last second's dy /
   1 s, at least 0), one at each of the first n accelerations of ``accels_mps2``: at 0 it keeps
   that speed (a standing car stands), the others are lane_paths' pull-away accelerations (the
   quartiles and 90th percentile of MONA train's drive-offs from below 2 m/s). The share keeps
   most of a small K the model's (turns.py's share, 0.2, gives 4 at K = 20: one acceleration
   fewer; 0.25 gives each of the five one sample).
4. ``Prediction.kinematic`` [B] counts them (n for a fired target).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .domain import displacement, moves_sideways, window_steps
from .errors import InputError
from .kinematics import ctra_rollout
from .lane_paths import LanePathMix


@dataclass(frozen=True)
class SidewaysMix:
    accels_mps2: tuple = (0.0,) + LanePathMix.pull_away_mps2  # rule 3 (empty: the rule is off)
    share: float = 0.25  # rule 3: of K

    @classmethod
    def off(cls) -> "SidewaysMix":
        """The rule off (no accelerations): the graphs' loop alone, e.g. for parity."""
        return cls(accels_mps2=())

    def __post_init__(self):
        if not 0.0 < self.share <= 1.0:
            raise InputError(f"sideways: share {self.share!r}; expected a share of K in (0, 1]")
        if not all(np.isfinite(a) and a >= 0 for a in self.accels_mps2):
            raise InputError(f"sideways: accels_mps2 {list(self.accels_mps2)}; expected accelerations >= 0 m/s^2 "
                             "along the heading, or none (the rule off)")


def mix_sideways(traj: np.ndarray, model: np.ndarray, hist: np.ndarray, mix: SidewaysMix, dt_s: float,
                 kinematic: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """traj [B, K, T, 2] (after turns.py), model [B, K, T, 2] (the samples before it), hist
    [B, T_h, 2], kinematic [B] (turns.py's counts) -> (trajectories, kinematic counts) by rules
    1-4. Inputs are not modified; nothing fires: ``traj`` and ``kinematic`` themselves."""
    idx = np.flatnonzero(moves_sideways(hist, dt_s)) if mix.accels_mps2 else np.zeros(0, np.int64)
    if not idx.size:
        return traj, kinematic
    b, k, t_f, _ = traj.shape
    acc = np.asarray(mix.accels_mps2[:max(1, int(round(k * mix.share)))], np.float64)
    n = acc.size
    w = window_steps(dt_s)
    v = np.maximum(displacement(hist[idx], -1, w)[:, 1] / (w * dt_s), 0.0)  # along +y, the last second
    roll = ctra_rollout(np.repeat(v, n), np.full(idx.size * n, np.pi / 2), np.tile(acc, idx.size)[:, None],
                        np.zeros((idx.size * n, 1)), t_f, dt_s)  # [idx * n, 1, T, 2]
    out, counts = traj.copy(), kinematic.copy()
    out[idx] = model[idx]  # rule 2
    out[idx, k - n:] = roll.reshape(idx.size, n, t_f, 2).astype(traj.dtype)
    counts[idx] = n
    return out, counts
