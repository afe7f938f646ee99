"""Per-stage training objectives as modules whose forward returns the loss (DDP-friendly)."""
from __future__ import annotations

import numpy as np
import torch
from torch import nn
from torch.nn import functional as F

from c2ftp.config import JOINT_PLACEMENTS, ConfigError
from c2ftp.losses.gaussian import (bivariate_nll, mean_error_vs_cv, min_of_k_ade, mixture_mean_sq_error,
                                  sample_bivariate)
from c2ftp.metrics.trajectory import STEPS_PER_S
from c2ftp.modules.coarse import CoarseModule
from c2ftp.modules.coarse_to_fine import CoarseToFine, coarse_to_fine, runtime_sampler
from c2ftp.modules.denoiser import Denoiser
from c2ftp_runtime.sampling import NOISES, check_choice, stratum_table


def true_mode(lat, lon, num_lon: int):
    return lat * num_lon + lon


def pick_mode(gauss, mode):
    """gauss [B, M, T, 5], mode [B] -> [B, T, 5]."""
    return gauss[torch.arange(gauss.shape[0], device=gauss.device), mode]


def stratify_one_group(z):
    """Latin hypercube over all K samples of a target (one mode: the runtime's
    sampling.latin_hypercube with a single group), z [B, K, ..., 2] -> same shape: per axis
    the K samples take the stratum midpoints Phi^-1((r + 0.5) / K) by the rank r of their draw."""
    k = z.shape[1]
    q = torch.from_numpy(stratum_table(k)[k]).to(z.device, z.dtype)
    return q[z.argsort(dim=1).argsort(dim=1)]


class LateralWeighting(nn.Module):
    """How the lateral head's cross-entropy weighs samples: focal (1 - p_true)^gamma and
    per-class weights (e.g. inverse training frequency), the weights normalised so that their
    mean over the batch is 1 (the loss keeps its scale). gamma 0 and no class weights: plain."""

    def __init__(self, gamma: float = 0.0, class_weight=None):
        super().__init__()
        self.gamma = float(gamma)
        w = None if class_weight is None else torch.as_tensor(class_weight, dtype=torch.float32)
        self.register_buffer("class_weight", w, persistent=False)

    @staticmethod
    def from_frequencies(gamma: float, lat_labels, num_lat: int, balance: float) -> "LateralWeighting":
        """class weight (frequency of the class among ``lat_labels``)^-balance (0: none)."""
        if not balance:
            return LateralWeighting(gamma)
        freq = np.bincount(np.asarray(lat_labels), minlength=num_lat) / max(1, len(lat_labels))
        return LateralWeighting(gamma, np.maximum(freq, 1e-6) ** -balance)

    def forward(self, p_lat, lat):
        logp = torch.log(p_lat.gather(1, lat[:, None])[:, 0] + 1e-9)
        w = torch.ones_like(logp)
        if self.gamma:
            w = w * (1.0 - logp.exp()).clamp_min(0.0) ** self.gamma
        if self.class_weight is not None:
            w = w * self.class_weight[lat]
        if self.gamma or self.class_weight is not None:
            w = w / w.mean().clamp_min(1e-9).detach()
        return -(w * logp).mean()


PLAIN = LateralWeighting()


def maneuver_ce(p_lat, p_lon, lat, lon, lat_weighting: LateralWeighting = PLAIN):
    eps = 1e-9
    return lat_weighting(p_lat, lat) + F.nll_loss(torch.log(p_lon + eps), lon)


def coarse_point_terms(coarse: CoarseModule, gauss, p_lat, p_lon, fut, lat, lon, mse_weight: float):
    """NLL of the truth under the true mode's Gaussian + ``mse_weight`` x the squared error
    (m^2) of the mixture mean. NLL alone lets hard samples buy a large sigma instead of a
    good mean, so the mean that a point forecast reads loses to constant velocity at 5 s."""
    loss = bivariate_nll(pick_mode(gauss, true_mode(lat, lon, coarse.cfg.num_lon)), fut)
    if mse_weight:
        probs = CoarseModule.mode_probs(p_lat, p_lon)
        loss = loss + mse_weight * mixture_mean_sq_error(gauss, probs, fut)
    return loss


class CoarseObjective(nn.Module):
    """MSE of the true mode's mean (warm-up), then its NLL (+ ``mse_weight`` x the mixture
    mean's squared error in m^2), plus maneuver cross-entropy."""

    def __init__(self, coarse: CoarseModule, mse_weight: float = 0.0, lat_weighting: LateralWeighting = PLAIN):
        super().__init__()
        self.coarse = coarse
        self.use_mse = True
        self.mse_weight = float(mse_weight)
        self.lat_weighting = lat_weighting

    def forward(self, hist, fut, nbrs, nbrs_mask, lat, lon):
        gauss, p_lat, p_lon = self.coarse(hist, nbrs, nbrs_mask)
        if self.use_mse:
            g = pick_mode(gauss, true_mode(lat, lon, self.coarse.cfg.num_lon))
            main = ((g[..., :2] - fut) ** 2).sum(-1).mean()
        else:
            main = coarse_point_terms(self.coarse, gauss, p_lat, p_lon, fut, lat, lon, self.mse_weight)
        return main + maneuver_ce(p_lat, p_lon, lat, lon, self.lat_weighting)


class DenoiserObjective(nn.Module):
    def __init__(self, denoiser: Denoiser, draws: int):
        super().__init__()
        self.denoiser, self.draws = denoiser, draws

    def forward(self, hist, fut, nbrs, nbrs_mask, lat, lon):
        chi = self.denoiser.context(hist, nbrs, nbrs_mask)
        return self.denoiser.noise_loss(fut, chi, self.draws)


NEAR_STEPS = STEPS_PER_S  # the near terms (joint and refine stages): the first second (minADE@1s of the reports)


class JointObjective(nn.Module):
    """Coarse trained through the frozen denoiser: min-of-K ADE of the refined samples of the
    true mode's Gaussian + maneuver cross-entropy (docs/DESIGN.md §3, stage 2), plus
    ``coarse_weight`` x the NLL of the truth under the true mode's Gaussian + ``mse_weight`` x
    the mixture mean's squared error relative to constant velocity's at 1, 2, .. 5 s
    (``mean_error_vs_cv``). The latter keeps the coarse mean a point forecast
    (min-of-K alone lets it drift: RMSE@1s 0.71 -> 2.14 m, docs/RESULTS.md, "Bundle 1.0") without pulling
    the sigmas towards calibration, which costs min-of-K (docs/RESULTS.md, "Training recipe").
    ``jerk_weight`` x the mean |third difference| of the K coarse samples the denoiser starts
    from (m per step^3, ``jerk``): min-of-K leaves the shape of a mode's mean and sigma over
    time free, and the samples grow rougher than real motion the longer this stage runs
    (docs/RESULTS.md, "Shipped edge model (bundle 1.5)"). ``near_weight`` x the min-of-K ADE
    of those coarse samples over the first NEAR_STEPS steps: the whole-trajectory term lets
    this stage trade the first second for the endpoint (docs/RESULTS.md, "Where the peer
    still wins")."""

    def __init__(self, coarse: CoarseModule, denoiser: Denoiser, k: int, steps: int,
                 coarse_weight: float = 0.0, mse_weight: float = 0.0, noise: str = "independent",
                 placement: str = "true_mode", lat_weighting: LateralWeighting = PLAIN,
                 jerk_weight: float = 0.0, near_weight: float = 0.0):
        super().__init__()
        check_choice("noise", noise, NOISES, ConfigError)
        check_choice("placement", placement, JOINT_PLACEMENTS, ConfigError)
        self.placement, self.lat_weighting = placement, lat_weighting
        self.coarse, self.denoiser, self.k, self.steps = coarse, denoiser, k, steps
        self.coarse_weight = float(coarse_weight)
        self.mse_weight = float(mse_weight)
        self.jerk_weight = float(jerk_weight)
        self.near_weight = float(near_weight)
        self.noise = noise  # train with the noise the bundle will sample with
        # the steps of the reported horizons (1-5 s): the first steps' constant-velocity error
        # is a few cm, and their ratio would swamp the loss
        spf = round(1.0 / coarse.spec.dt_s)
        self.horizon_steps = [spf * h - 1 for h in range(1, coarse.spec.num_fut_steps // spf + 1)]
        for p in self.denoiser.parameters():
            p.requires_grad_(False)

    def chain(self, hist, nbrs, nbrs_mask, placement: str, mode=None, z=None) -> CoarseToFine:
        """The model (coarse_to_fine) with this stage's samples: "by_probability" the runtime's
        placement (runtime_samples), "true_mode" all K from ``mode``'s Gaussian (default the
        most probable; ``z`` [B, K, T, 2] fixed draws, else one torch draw per sample)."""
        if placement == "by_probability":
            sample = self.runtime_samples
        else:
            def sample(gauss, probs):
                g = pick_mode(gauss, probs.argmax(-1) if mode is None else mode)
                return sample_bivariate(g, self.trajectory_draws(g) if z is None else z)
        return coarse_to_fine(self.coarse, self.denoiser, hist, nbrs, nbrs_mask, self.steps, sample)

    def trajectory_draws(self, g):
        """One torch draw per sample shared over its steps (c2ftp_runtime.sampling.trajectory_noise)."""
        z = torch.randn(g.shape[0], self.k, 1, 2, device=g.device)
        if self.noise == "latin_hypercube":
            z = stratify_one_group(z)
        return z.expand(-1, -1, g.shape[1], -1)

    def refined(self, hist, nbrs, nbrs_mask, mode=None, z=None, samples_out=None):
        """The refined samples of ``mode``'s Gaussian (chain "true_mode") -> (pred, p_lat, p_lon)."""
        out = self.chain(hist, nbrs, nbrs_mask, "true_mode", mode, z)
        if samples_out is not None:
            samples_out.append(out.samples)
        return out.refined, out.p_lat, out.p_lon

    def runtime_samples(self, gauss, probs):
        """The K samples as the runtime places them (by predicted probability, Latin
        hypercube within each mode's group), differentiable in gauss: [B, K, T, 2]."""
        from c2ftp_runtime.sampling import latin_hypercube, sample_modes
        b, _, tf, _ = gauss.shape
        modes = sample_modes(probs.detach().cpu().numpy(), self.k, "by_probability")  # [B, K]
        z = torch.randn(b, self.k, 2)
        if self.noise == "latin_hypercube":
            z = torch.from_numpy(latin_hypercube(z.numpy(), modes))
        g = gauss[torch.arange(b)[:, None], torch.from_numpy(modes).to(gauss.device)]  # [B, K, T, 5]
        # each sample from its own mode's Gaussian: B K targets of one sample each (as draw_samples)
        z = z.to(gauss.device).reshape(b * self.k, 1, 1, 2).expand(-1, -1, tf, -1)
        return sample_bivariate(g.reshape(b * self.k, tf, 5), z).reshape(b, self.k, tf, 2)

    def placed_refined(self, hist, nbrs, nbrs_mask):
        """The refined samples of the runtime's placement (chain "by_probability") -> (pred, p_lat, p_lon)."""
        out = self.chain(hist, nbrs, nbrs_mask, "by_probability")
        return out.refined, out.p_lat, out.p_lon

    def forward(self, hist, fut, nbrs, nbrs_mask, lat, lon):
        mode = true_mode(lat, lon, self.coarse.cfg.num_lon)
        out = self.chain(hist, nbrs, nbrs_mask, self.placement, mode)
        p_lat, p_lon = out.p_lat, out.p_lon
        loss = min_of_k_ade(out.refined, fut) + maneuver_ce(p_lat, p_lon, lat, lon, self.lat_weighting)
        if self.coarse_weight:
            loss = loss + self.coarse_weight * bivariate_nll(pick_mode(out.gauss, mode), fut)
        if self.mse_weight:
            loss = loss + self.mse_weight * mean_error_vs_cv(
                out.gauss, out.probs, fut, self.coarse.constant_velocity(hist), steps=self.horizon_steps)
        if self.jerk_weight:
            loss = loss + self.jerk_weight * jerk(out.samples).mean()
        if self.near_weight:
            loss = loss + self.near_weight * min_of_k_ade(out.samples[:, :, :NEAR_STEPS], fut[:, :NEAR_STEPS])
        return loss


class VlstmObjective(nn.Module):
    def __init__(self, model):
        super().__init__()
        self.model = model

    def forward(self, hist, fut, nbrs, nbrs_mask, lat, lon):
        return ((self.model(hist) - fut) ** 2).sum(-1).mean()


def jerk(traj):
    """Mean |third difference| of trajectories [..., T, 2] over their steps (m per step^3) ->
    [...] (torch twin of c2ftp.metrics.trajectory.jerk, the reported metric)."""
    d3 = traj[..., 3:, :] - 3 * traj[..., 2:-1, :] + 3 * traj[..., 1:-2, :] - traj[..., :-3, :]
    return d3.norm(dim=-1).mean(-1)


class RefineObjective(nn.Module):
    """The denoiser fine-tuned where it is used (stage 3): the runtime's K coarse samples of
    the frozen coarse module (c2ftp_runtime.sampling.draw_samples: the bundle's placement and
    noise) are refined by the unrolled tau-step reverse loop, and the loss is

        min_k ADE_k + fde_weight min_k FDE_k + sample_weight mean_k ADE_k + jerk_weight mean_k jerk_k
            + near_weight min_k ADE_k(first NEAR_STEPS steps)

    on the refined samples (metres). Stage 1 only taught the estimator to remove white
    Gaussian noise from true futures; here it learns to correct the coarse samples it will
    start from, and the jerk term keeps the steps from adding roughness. tau cycles through
    ``taus`` batch by batch so that one estimator serves every tabulated schedule. The near
    term weighs the first NEAR_STEPS steps (the first second) once more:
    the near horizon the whole-trajectory terms let the refinement trade for the endpoint."""

    def __init__(self, coarse: CoarseModule, denoiser: Denoiser, k: int, taus, placement: str, noise: str,
                 fde_weight: float = 1.0, sample_weight: float = 0.1, jerk_weight: float = 1.0, seed: int = 0,
                 near_weight: float = 0.0, blend=None):
        super().__init__()
        self.coarse, self.denoiser, self.k = coarse, denoiser, int(k)
        self.taus = tuple(int(t) for t in taus)
        self.placement, self.noise = placement, noise
        self.fde_weight, self.sample_weight, self.jerk_weight = float(fde_weight), float(sample_weight), float(jerk_weight)
        self.near_weight = float(near_weight)
        # the refinement's weight per future step the loss sees (RefineSettings.blend), None: 1
        w = None if blend is None else torch.as_tensor(np.asarray(blend, dtype=np.float32))
        self.register_buffer("blend", None if w is None else w[None, None, :, None], persistent=False)
        self.seed = int(seed)
        self.calls = 0
        for p in self.coarse.parameters():
            p.requires_grad_(False)
        self.coarse.eval()

    def train(self, mode: bool = True):
        super().train(mode)
        self.coarse.eval()  # frozen: its samples are the runtime's
        return self

    def coarse_samples(self, hist, nbrs, nbrs_mask, seed: int):
        """[B, K, 25, 2] float32 tensor: the samples the runtime would start the loop from."""
        with torch.no_grad():
            gauss, p_lat, p_lon = self.coarse(hist, nbrs, nbrs_mask)
            return runtime_sampler(self.k, self.placement, self.noise, seed)(gauss, CoarseModule.mode_probs(p_lat, p_lon))

    def losses(self, pred, fut):
        err = (pred - fut[:, None]).norm(dim=-1)  # [B, K, T]
        ade, fde = err.mean(-1), err[..., -1]
        return {"min_ade": ade.min(1).values.mean(), "min_fde": fde.min(1).values.mean(),
                "mean_ade": ade.mean(), "jerk": jerk(pred).mean(),
                "min_ade_near": err[..., :NEAR_STEPS].mean(-1).min(1).values.mean()}

    def total(self, t: dict):
        """The loss of ``losses``' terms (the training loss, and the refine stage's val score)."""
        return (t["min_ade"] + self.fde_weight * t["min_fde"] + self.sample_weight * t["mean_ade"]
                + self.jerk_weight * t["jerk"] + self.near_weight * t["min_ade_near"])

    def output(self, samples, refined):
        """What the runtime returns: coarse + w (refined - coarse) with the blend, else refined."""
        return refined if self.blend is None else samples + self.blend * (refined - samples)

    def forward(self, hist, fut, nbrs, nbrs_mask, lat, lon):
        tau = self.taus[self.calls % len(self.taus)]
        # a fresh Philox seed per batch (the runtime's noise chain, other draws each call)
        samples = self.coarse_samples(hist, nbrs, nbrs_mask, self.seed * 1_000_003 + self.calls)
        self.calls += 1
        chi = self.denoiser.context(hist, nbrs, nbrs_mask)
        return self.total(self.losses(self.output(samples, self.denoiser.refine(samples, chi, tau)), fut))


class WtaObjective(nn.Module):
    """Winner-takes-all for the K-head MLP peer (c2ftp/modules/wta.py): per sample the head
    with the least ADE (mean Euclidean distance over the 25 steps, metres) is the winner; the
    loss is the winner's ADE (the other heads get no regression gradient) + ``ce_weight`` x
    the cross-entropy of the logits with the winner's index as the target."""

    def __init__(self, model, ce_weight: float = 1.0):
        super().__init__()
        self.model = model
        self.ce_weight = ce_weight

    @staticmethod
    def winner(traj, fut):
        """traj [B, K, T, 2], fut [B, T, 2] -> (per-head ADE [B, K], winner index [B])."""
        ade = (traj - fut[:, None]).norm(dim=-1).mean(-1)
        return ade, ade.detach().argmin(-1)

    def terms(self, traj, logits, fut) -> dict:
        ade, best = self.winner(traj, fut)
        reg = ade.gather(1, best[:, None])[:, 0]  # [B]
        return {"reg": reg.mean(), "ce": F.cross_entropy(logits, best), "winner": best, "reg_per_sample": reg}

    def forward(self, hist, fut, nbrs, nbrs_mask, lat, lon):
        traj, logits = self.model(hist, nbrs, nbrs_mask)
        t = self.terms(traj, logits, fut)
        return t["reg"] + self.ce_weight * t["ce"]
