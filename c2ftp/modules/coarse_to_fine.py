"""The model put together once on the torch side: coarse module -> mode probabilities -> K
samples of its Gaussians -> the denoiser's context -> tau reverse steps (docs/DESIGN.md §3;
the runtime's twin is c2ftp_runtime.predictor.Predictor). Evaluation (predict_checkpoint),
the benchmark (TorchPredictor) and the joint stage's training call ``coarse_to_fine``; only
where the K samples come from differs (``runtime_sampler``: the runtime's Philox chain, also
the refinement stage's start; the joint stage: differentiable draws)."""
from __future__ import annotations

from typing import Callable, NamedTuple

import torch

from .coarse import CoarseModule


class CoarseToFine(NamedTuple):
    refined: torch.Tensor  # [B, K, T, 2] m: the samples after the reverse loop
    samples: torch.Tensor  # [B, K, T, 2] m: the coarse samples it started from
    gauss: torch.Tensor  # [B, M, T, 5] the coarse module's Gaussians
    probs: torch.Tensor  # [B, M] P(mode) = P(lat) P(lon)
    p_lat: torch.Tensor  # [B, num_lat]
    p_lon: torch.Tensor  # [B, num_lon]


Sampler = Callable[[torch.Tensor, torch.Tensor], torch.Tensor]  # (gauss, probs) -> [B, K, T, 2]


def runtime_sampler(k: int, placement: str, noise: str, seed: int, first_target: int = 0) -> Sampler:
    """The runtime's K samples (c2ftp_runtime.sampling.draw_samples: placement, noise, target j
    drawn from Philox (seed, first_target + j)), as a tensor on gauss's device; not
    differentiable."""
    from c2ftp_runtime.sampling import draw_samples

    def sample(gauss, probs):
        g, p = gauss.detach().cpu().numpy(), probs.detach().cpu().numpy()
        return torch.from_numpy(draw_samples(g, p, k, placement, noise, seed, first_target=first_target)).to(gauss.device)
    return sample


def coarse_to_fine(coarse: CoarseModule, denoiser, hist, nbrs, nbrs_mask, steps: int, sample: Sampler,
                   cells=None) -> CoarseToFine:
    """hist [B, 16, 2] and the neighbours: dense (nbrs [B, 39, 16, 2], nbrs_mask [B, 39]) or,
    with ``cells``, packed slots (nbrs [B, S, 16, 2], cells [B, S], nbrs_mask [B, S]); the
    denoiser's context reads the same neighbours, without gradients (the denoiser is frozen
    where this chain trains: the joint stage). ``sample(gauss, probs)`` gives the K samples."""
    if cells is None:
        gauss, p_lat, p_lon = coarse(hist, nbrs, nbrs_mask)
    else:
        gauss, p_lat, p_lon = coarse.forward_slots(hist, nbrs, cells, nbrs_mask)
    probs = CoarseModule.mode_probs(p_lat, p_lon)
    samples = sample(gauss, probs)
    with torch.no_grad():
        chi = denoiser.context(hist, nbrs, nbrs_mask)
    return CoarseToFine(denoiser.refine(samples, chi, steps), samples, gauss, probs, p_lat, p_lon)
