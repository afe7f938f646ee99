"""Diffusion schedule tables and the reverse step (docs/DESIGN.md §3, paper Algorithm 1).

The tables are computed once (here, at export time) and stored in the bundle's manifest;
the runtime rebuilds a ``Scheduler`` from those stored numbers, never from constants of
its own. The caller owns the loop::

    for t in sched.timesteps(tau):            # tau-1, ..., 0
        eps = estimator(y, context, sched.betas[t])
        y = sched.step(eps, t, y, noise)     # noise: None when eta == 0

Indices are 0-based: step t uses beta_t = betas[t], betas[0] = beta_1 of the paper.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .errors import InputError


def linear_betas(num_steps: int, beta_start: float, beta_end: float) -> np.ndarray:
    """(1) beta_t linear from beta_start to beta_end over num_steps steps."""
    if num_steps < 1:
        raise InputError(f"num_steps={num_steps}; expected >= 1")
    return np.linspace(beta_start, beta_end, num_steps, dtype=np.float64)


@dataclass(frozen=True)
class Scheduler:
    betas: np.ndarray  # [T] float64
    eta: float = 0.0

    def __post_init__(self):
        b = np.asarray(self.betas, dtype=np.float64)
        if b.ndim != 1 or b.size == 0 or np.any(b <= 0) or np.any(b >= 1):
            raise InputError("betas must be a non-empty 1-D table with 0 < beta < 1")
        object.__setattr__(self, "betas", b)

    @property
    def num_steps(self) -> int:
        return int(self.betas.shape[0])

    @property
    def alphas(self) -> np.ndarray:
        return 1.0 - self.betas  # (2) alpha_t = 1 - beta_t

    @property
    def alpha_bars(self) -> np.ndarray:
        return np.cumprod(self.alphas)  # (3) alpha_bar_t = prod_{s<=t} alpha_s

    def timesteps(self, tau: int) -> np.ndarray:
        """(4) the tau-step schedule: the last tau reverse steps, t = tau-1, ..., 0."""
        if not (isinstance(tau, (int, np.integer)) and 1 <= tau <= self.num_steps):
            raise InputError(f"tau={tau!r}; expected an integer in 1..{self.num_steps}")
        return np.arange(int(tau) - 1, -1, -1)

    def coefficients(self, t: int) -> tuple[float, float, float]:
        """(5) y_{t-1} = a_t * y_t - b_t * eps + c_t * z with
        a_t = 1/sqrt(alpha_t), b_t = (1-alpha_t) / (sqrt(1-alpha_bar_t) sqrt(alpha_t)),
        c_t = eta * sqrt(beta_t)."""
        alpha = self.alphas[t]
        a = 1.0 / np.sqrt(alpha)
        b = (1.0 - alpha) / (np.sqrt(1.0 - self.alpha_bars[t]) * np.sqrt(alpha))
        c = self.eta * np.sqrt(self.betas[t])
        return float(a), float(b), float(c)

    def table(self, tau: int) -> dict:
        """The tabulated schedule for tau steps: t, beta_t and the step coefficients."""
        ts = self.timesteps(tau)
        coef = np.array([self.coefficients(int(t)) for t in ts])
        return {"t": ts.tolist(), "beta": self.betas[ts].tolist(), "a": coef[:, 0].tolist(),
                "b": coef[:, 1].tolist(), "c": coef[:, 2].tolist()}

    def step(self, eps: np.ndarray, t: int, y: np.ndarray, noise: np.ndarray | None = None,
             out: np.ndarray | None = None) -> np.ndarray:
        """One reverse update (5); ``out`` may be ``y`` itself to update in place."""
        a, b, c = self.coefficients(t)
        if c != 0.0 and (noise is None or noise.shape != y.shape):
            raise InputError(f"eta={self.eta} needs noise of shape {y.shape}")
        return reverse_update(y, eps, a, b, c, noise if c != 0.0 else None, out=out)

    def add_noise(self, y0: np.ndarray, eps: np.ndarray, t) -> np.ndarray:
        """(6) forward process q(y_t | y_0) = sqrt(alpha_bar_t) y0 + sqrt(1-alpha_bar_t) eps."""
        ab = self.alpha_bars[np.asarray(t)]
        ab = ab.reshape(ab.shape + (1,) * (y0.ndim - ab.ndim))
        return np.sqrt(ab) * y0 + np.sqrt(1.0 - ab) * eps


def reverse_update(y: np.ndarray, eps: np.ndarray, a, b, c, noise: np.ndarray | None = None,
                   out: np.ndarray | None = None) -> np.ndarray:
    """(5) with given coefficients, in y's dtype: out = a y - b eps (+ c z). The one numpy form
    of the update (Scheduler.step, the Predictor's numpy path); the native core's
    reverse_step computes the same float32 operations in the same order."""
    if eps.shape != y.shape:
        raise InputError(f"eps shape {eps.shape} != y shape {y.shape}")
    f = y.dtype.type
    out = np.multiply(y, f(a), out=out)
    out -= f(b) * eps
    if noise is not None:
        out += f(c) * noise
    return out
