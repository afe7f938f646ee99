"""Bivariate Gaussian negative log-likelihood (sigma = standard deviation)."""
from __future__ import annotations

import math

import torch

LOG_2PI = math.log(2.0 * math.pi)


def bivariate_nll(gauss, target, rho_eps: float = 1e-6):
    """Mean NLL of target [..., 2] under gauss [..., 5] = (mu_x, mu_y, sigma_x, sigma_y, rho).

    -log N = log 2pi + log sx + log sy + 0.5 log(1 - rho^2)
             + (zx^2 + zy^2 - 2 rho zx zy) / (2 (1 - rho^2)),  z = (x - mu) / sigma.
    """
    mx, my, sx, sy, rho = gauss.unbind(-1)
    zx = (target[..., 0] - mx) / sx
    zy = (target[..., 1] - my) / sy
    one_m = (1.0 - rho * rho).clamp_min(rho_eps)
    nll = LOG_2PI + torch.log(sx) + torch.log(sy) + 0.5 * torch.log(one_m) + \
        (zx * zx + zy * zy - 2.0 * rho * zx * zy) / (2.0 * one_m)
    return nll.mean()


def sample_bivariate(gauss, z):
    """Re-parameterised samples: gauss [B, T, 5], z [B, K, T, 2] standard normal ->
    [B, K, T, 2]: x = mu_x + sx z1, y = mu_y + sy (rho z1 + sqrt(1 - rho^2) z2)."""
    g = gauss[:, None]
    mx, my, sx, sy, rho = g.unbind(-1)
    z1, z2 = z[..., 0], z[..., 1]
    x = mx + sx * z1
    y = my + sy * (rho * z1 + torch.sqrt((1.0 - rho * rho).clamp_min(0.0)) * z2)
    return torch.stack([x, y], dim=-1)


def min_of_k_ade(pred, target):
    """min_k mean_t ||Y - Y_k||: pred [B, K, T, 2], target [B, T, 2] -> mean over B."""
    d = torch.linalg.norm(pred - target[:, None], dim=-1).mean(-1)  # [B, K]
    return d.min(dim=1).values.mean()


def mixture_mean(gauss, probs):
    """sum_m P(m) mu_m: gauss [B, M, T, 5], probs [B, M] -> [B, T, 2] (torch twin of
    c2ftp_runtime.sampling.mixture_mean)."""
    return (probs[:, :, None, None] * gauss[..., :2]).sum(1)


def mixture_mean_sq_error(gauss, probs, target):
    """Mean squared error in m^2 of the mixture mean sum_m P(m) mu_m: gauss [B, M, T, 5],
    probs [B, M], target [B, T, 2] (unscaled, as the RMSE it is judged by)."""
    mean = mixture_mean(gauss, probs)
    return ((mean - target) ** 2).sum(-1).mean()


def mean_error_vs_cv(gauss, probs, target, cv, steps=None):
    """The mixture mean's squared error relative to constant velocity's at the future steps
    ``steps`` (default all), averaged over them:
    mean_t [sum_b ||mean_bt - y_bt||^2 / sum_b ||cv_bt - y_bt||^2] (the denominator a
    constant of the batch). 1 = level with constant velocity on average; each horizon weighs
    alike, where plain m^2 is dominated by 5 s."""
    mean = mixture_mean(gauss, probs)
    if steps is not None:
        mean, target, cv = mean[:, steps], target[:, steps], cv[:, steps]
    num = ((mean - target) ** 2).sum(-1).sum(0)  # [T]
    den = ((cv - target) ** 2).sum(-1).sum(0).detach().clamp_min(1e-6)
    return (num / den).mean()
