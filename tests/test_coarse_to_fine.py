"""The model put together once (c2ftp/modules/coarse_to_fine.py): what each part is handed, in
order, and the runtime's sample chain as a sampler."""
from __future__ import annotations

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from c2ftp.modules.coarse_to_fine import coarse_to_fine, runtime_sampler  # noqa: E402
from c2ftp_runtime.sampling import draw_samples  # noqa: E402


class Coarse:
    def __init__(self, gauss, p_lat, p_lon):
        self.out, self.calls = (gauss, p_lat, p_lon), []

    def __call__(self, hist, nbrs, mask):
        self.calls.append(("dense", hist, nbrs, mask))
        return self.out

    def forward_slots(self, hist, nbrs, cells, mask):
        self.calls.append(("slots", hist, nbrs, cells, mask))
        return self.out


class Denoiser:
    def __init__(self):
        self.calls = []

    def context(self, hist, nbrs, mask):
        self.calls.append(("context", nbrs, mask, torch.is_grad_enabled()))
        return torch.full((hist.shape[0], 3), 7.0)

    def refine(self, samples, chi, steps):
        self.calls.append(("refine", chi, steps))
        return samples + steps


def parts(b=2):
    gauss = torch.randn(b, 6, 25, 5)
    gauss[..., 2:4] = gauss[..., 2:4].abs() + 0.1
    gauss[..., 4] = 0.3
    return gauss, torch.tensor([[0.2, 0.5, 0.3]] * b), torch.tensor([[0.6, 0.4]] * b)


@pytest.mark.parametrize("slots", [False, True])
def test_coarse_then_samples_then_context_then_the_reverse_steps(slots):
    gauss, p_lat, p_lon = parts()
    coarse, den, seen = Coarse(gauss, p_lat, p_lon), Denoiser(), []
    hist, nbrs, mask, cells = torch.zeros(2, 16, 2), torch.ones(2, 4, 16, 2), torch.ones(2, 4, dtype=torch.bool), torch.arange(4)

    def sample(g, probs):
        seen.append((g, probs))
        return torch.ones(2, 5, 25, 2)
    out = coarse_to_fine(coarse, den, hist, nbrs, mask, 3, sample, cells=cells if slots else None)
    assert coarse.calls[0][0] == ("slots" if slots else "dense") and coarse.calls[0][2] is nbrs
    assert (coarse.calls[0][3] is cells) if slots else (coarse.calls[0][3] is mask)
    assert seen[0][0] is gauss and torch.allclose(seen[0][1][0], torch.tensor([0.12, 0.08, 0.3, 0.2, 0.18, 0.12]))
    (_, c_nbrs, c_mask, grad), (_, chi, steps) = den.calls
    assert c_nbrs is nbrs and c_mask is mask and not grad and steps == 3 and float(chi[0, 0]) == 7.0
    assert torch.equal(out.refined, torch.full((2, 5, 25, 2), 4.0)) and torch.equal(out.samples, torch.ones(2, 5, 25, 2))
    assert out.gauss is gauss and out.p_lat is p_lat and out.p_lon is p_lon and torch.equal(out.probs, seen[0][1])


@pytest.mark.parametrize("placement,noise", [("top_mode", "independent"), ("by_probability", "latin_hypercube")])
def test_the_runtime_sampler_is_the_runtimes_chain_from_the_first_target(placement, noise):
    gauss, p_lat, p_lon = parts(3)
    probs = (p_lat[:, :, None] * p_lon[:, None, :]).flatten(1)
    got = runtime_sampler(20, placement, noise, seed=5, first_target=7)(gauss.requires_grad_(), probs)
    want = draw_samples(gauss.detach().numpy(), probs.numpy(), 20, placement, noise, 5, first_target=7)
    assert isinstance(got, torch.Tensor) and np.array_equal(got.numpy(), want)
    assert not np.array_equal(runtime_sampler(20, placement, noise, seed=5)(gauss, probs).numpy(), want)
