"""torch vs onnxruntime parity: max abs / rel error and the worst index, per graph and
for the whole tau-step loop."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import torch

from c2ftp.training import checkpoint
from c2ftp_runtime.errors import InputError
from c2ftp_runtime.predictor import Predictor
from c2ftp_runtime.sideways import SidewaysMix
from c2ftp_runtime.sampling import draw_samples, standard_normal

REL_FLOOR = 1e-3  # relative error is |a - b| / max(|a|, REL_FLOOR)


def compare(ref: np.ndarray, got: np.ndarray) -> dict:
    ref = np.asarray(ref, np.float64)
    got = np.asarray(got, np.float64)
    if ref.shape != got.shape:
        raise InputError(f"shape {got.shape} != reference {ref.shape}")
    err = np.abs(ref - got)
    rel = err / np.maximum(np.abs(ref), REL_FLOOR)
    worst = np.unravel_index(int(np.argmax(err)), err.shape)
    return {"max_abs": float(err.max()), "max_rel": float(rel.max()),
            "worst_index": [int(i) for i in worst], "ref_at_worst": float(ref[worst]),
            "got_at_worst": float(got[worst])}


def closed_form_refine(denoiser, samples_m, chi, tau: int, beta_start: float, beta_end: float,
                       num_steps: int):
    """The reverse loop in torch with its schedule from the closed forms alone (linear beta,
    alpha = 1 - beta, alpha_bar = cumprod alpha; eta = 0), independent of the runtime's
    Scheduler and of the tables in the manifest, so that a schedule bug fails parity."""
    betas = torch.linspace(beta_start, beta_end, num_steps, dtype=torch.float64)
    alphas = 1.0 - betas
    alpha_bars = torch.cumprod(alphas, 0)
    y = samples_m / denoiser.scale
    for t in range(tau - 1, -1, -1):
        eps = denoiser.eps(y, chi, betas[t].float().expand(y.shape[0]))
        a = float(1.0 / alphas[t].sqrt())
        b = float((1.0 - alphas[t]) / ((1.0 - alpha_bars[t]).sqrt() * alphas[t].sqrt()))
        y = a * y - b * eps
    return y * denoiser.scale


def parity(run_dir: Path, bundle_dir: Path, hist, nbrs, nbrs_mask, steps=(3, 10, 15),
           k: int = 20, seed: int = 0) -> dict:
    """Report for each graph and for the whole loop at every tau in ``steps``."""
    coarse, denoiser, preset = checkpoint.load_run(run_dir)
    mc = preset.model
    if mc.eta != 0.0:
        raise InputError(f"eta={mc.eta}: parity compares the deterministic loop; expected eta = 0")
    # the training path (dense grid in, only occupied slots encoded), to check that it matches
    # the exported one (packed slots, every slot encoded)
    th = {n: torch.from_numpy(a) for n, a in (("hist", hist), ("nbrs", nbrs), ("mask", nbrs_mask))}
    rep = {"n_samples": int(hist.shape[0]), "k": k, "graphs": {}, "loop": {}}
    with torch.no_grad():
        gauss, p_lat, p_lon = coarse(th["hist"], th["nbrs"], th["mask"])
        probs = coarse.mode_probs(p_lat, p_lon)
        chi = denoiser.context(th["hist"], th["nbrs"], th["mask"])
        pred = Predictor(bundle_dir, steps=steps[0], k=k, seed=seed)
        feeds, ctx_feeds = pred.graph_feeds(hist, nbrs, nbrs_mask)
        o_gauss, o_probs = pred.coarse.run(feeds)
        (o_chi,) = pred.context.run(ctx_feeds)
        rep["graphs"]["coarse.gauss"] = compare(gauss.numpy(), o_gauss)
        rep["graphs"]["coarse.mode_probs"] = compare(probs.numpy(), o_probs)
        rep["graphs"]["context"] = compare(chi.numpy(), o_chi)
        y = standard_normal(seed + 7, (hist.shape[0], k, 25, 2))
        beta = np.full(hist.shape[0], 0.01, np.float32)
        eps_t = denoiser.eps(torch.from_numpy(y), chi, torch.from_numpy(beta)).numpy()
        (eps_o,) = pred.estimator.run({"y": y, "context": chi.numpy(), "beta": beta})
        rep["graphs"]["estimator"] = compare(eps_t, eps_o)
        for tau in steps:
            # the loop alone: the runtime's sideways rule off (a plain export mixes no turns)
            p_tau = Predictor(bundle_dir, steps=tau, k=k, seed=seed, sideways_mix=SidewaysMix.off())
            out = p_tau.predict(hist, nbrs, nbrs_mask)
            mode = probs.argmax(-1)
            # the runtime's sample chain (sampling.draw_samples) on torch's coarse outputs: the
            # bundle's placement and noise, target i from (seed, i)
            smp = torch.from_numpy(draw_samples(gauss.numpy(), probs.numpy(), k, p_tau.placement, p_tau.noise, seed))
            ref = closed_form_refine(denoiser, smp, chi, tau, mc.beta_start,
                                     mc.beta_end, mc.num_diffusion_steps).numpy()
            rep["loop"][str(tau)] = compare(ref, out.trajectories)
            rep["loop"][str(tau)]["modes_agree"] = bool(np.all(mode.numpy() == out.mode))
    rep["max_abs_loop_m"] = float(np.max([v["max_abs"] for v in rep["loop"].values()]))  # nan if any is
    return rep


def format_report(rep: dict) -> str:
    lines = [f"parity on {rep['n_samples']} samples, K = {rep['k']} (torch eager vs onnxruntime, fp32)",
             f"{'what':<22}{'max abs':>12}{'max rel':>12}  worst index"]
    for name, r in list(rep["graphs"].items()) + [(f"loop tau={t}", r) for t, r in rep["loop"].items()]:
        lines.append(f"{name:<22}{r['max_abs']:>12.3e}{r['max_rel']:>12.3e}  {r['worst_index']}")
    return "\n".join(lines)
