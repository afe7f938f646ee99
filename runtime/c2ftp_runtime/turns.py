"""Kinematic samples for a history that turns: the rule by which the Predictor swaps some of a
target's K model samples for CTRA rollouts (kinematics.py) that keep turning.

The model rarely saw a car turn (its training roads are straight: docs/RESULTS.md, "Turning"),
and from a turning history it predicts the road straight ahead. Where the history itself turns,
a rollout that keeps the present turn rate is the prior a planner would want among the K:

1. The target's speed and yaw rate now (domain.motion_now: the last second's chord against the
   one before it).
2. It *turns* when it moves (speed >= domain.MOVING_MPS) and |yaw rate| >= ``min_yaw_rate_rad_s``.
3. A turning target's last ``n = round(K * share)`` samples (under the by-probability placement,
   those of its least probable modes) are replaced; the others stay the model's.
4. Sample j of the n is the CTRA rollout (kinematics.ctra_rollout from ctra_state, along the
   motion) of the pair j of ``pairs()`` (cycled): accelerations x multiples of the yaw rate now
   (the turn eased, kept, tightened).
5. ``Prediction.kinematic`` [B] says how many of each target's samples came from this rule
   (0: all K are the model's).

The parameters live in the bundle's manifest (``sampling.turns``, format 1.7), chosen on
validation splits with real and bent scenes (c2ftp/evaluation/turn_mix.py); a bundle without
them mixes nothing.
"""
from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from .domain import MOVING_MPS, motion_now
from .kinematics import ctra_rollout, ctra_state


@dataclass(frozen=True)
class TurnMix:
    min_yaw_rate_rad_s: float  # rule 2
    share: float  # rule 3: the share of K replaced, in (0, 1]
    accels: tuple = (-1.0, 0.0)  # m/s^2, rule 4
    omega_scales: tuple = (1.0, 0.5, 1.5)  # x the yaw rate now, rule 4

    def check(self, where: str = "sampling.turns") -> None:
        if not (np.isfinite(self.min_yaw_rate_rad_s) and self.min_yaw_rate_rad_s > 0):
            raise ValueError(f"{where}: min_yaw_rate_rad_s {self.min_yaw_rate_rad_s!r}; expected a positive rad/s")
        if not 0.0 < self.share <= 1.0:
            raise ValueError(f"{where}: share {self.share!r}; expected a share of K in (0, 1]")
        if not self.accels or not self.omega_scales:
            raise ValueError(f"{where}: accels {list(self.accels)} / omega_scales {list(self.omega_scales)}; "
                             "expected at least one of each")

    def pairs(self) -> tuple[np.ndarray, np.ndarray]:
        """(accel [P], omega scale [P]): every omega scale for the first acceleration, then the next."""
        a = np.repeat(np.asarray(self.accels, np.float64), len(self.omega_scales))
        s = np.tile(np.asarray(self.omega_scales, np.float64), len(self.accels))
        return a, s

    def to_json(self) -> dict:
        d = asdict(self)
        return {k: list(v) if isinstance(v, tuple) else v for k, v in d.items()}

    @classmethod
    def from_json(cls, d: dict) -> "TurnMix":
        out = cls(min_yaw_rate_rad_s=float(d["min_yaw_rate_rad_s"]), share=float(d["share"]),
                  accels=tuple(float(v) for v in d.get("accels", cls.accels)),
                  omega_scales=tuple(float(v) for v in d.get("omega_scales", cls.omega_scales)))
        out.check()
        return out


def turning(hist: np.ndarray, mix: TurnMix, dt_s: float) -> tuple[np.ndarray, np.ndarray]:
    """hist [B, T_h, 2] -> (turns [B] bool, yaw rate now [B] rad/s) by rules 1-2."""
    m = motion_now(hist, dt_s)
    return (m["speed"] >= MOVING_MPS) & (np.abs(m["yaw_rate"]) >= mix.min_yaw_rate_rad_s), m["yaw_rate"]


def mix_in(traj: np.ndarray, hist: np.ndarray, mix: TurnMix | None, dt_s: float) -> tuple[np.ndarray, np.ndarray]:
    """traj [B, K, T, 2] (the model's samples), hist [B, T_h, 2] -> (trajectories with the
    turning targets' last n samples replaced, kinematic counts [B] int64) by rules 1-5; ``mix``
    None: unchanged, counts 0. ``traj`` is not modified."""
    b, k, t_f, _ = traj.shape
    counts = np.zeros(b, dtype=np.int64)
    if mix is None:
        return traj, counts
    turns, yaw = turning(hist, mix, dt_s)
    n = min(k, max(1, int(round(k * mix.share))))
    idx = np.flatnonzero(turns)
    if not idx.size:
        return traj, counts
    a, scale = mix.pairs()
    j = np.arange(n) % a.size
    acc = np.broadcast_to(a[j], (idx.size, n))
    om = yaw[idx, None] * scale[j][None, :]
    speed, heading = ctra_state(np.asarray(hist[idx], np.float64), dt_s, acc, om, "motion")
    roll = ctra_rollout(speed.reshape(-1), heading.reshape(-1), acc.reshape(-1, 1), om.reshape(-1, 1), t_f, dt_s)
    out = traj.copy()
    out[idx, k - n:] = roll.reshape(idx.size, n, t_f, 2).astype(traj.dtype)
    counts[idx] = n
    return out, counts
