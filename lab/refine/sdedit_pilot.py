"""SDEdit-style starts for the fine stage (issue: a start the denoiser knows): the shipped bundle's
estimator run from its coarse samples along other schedules, scored against those coarse samples
at every horizon on the whole val splits (sampling seeds 0-2), without the bundle's blend ramp
(w = 1: the refinement itself) and with it.

Schedules ("start t_s, n steps"):
- ddpm tau: the shipped loop, the coarse sample taken as y_{tau-1}, t = tau-1 .. 0 (scheduler.py (4)-(5));
- ddim t_s/n: the coarse sample taken as y_{t_s} as it is, then n DDIM steps (eta 0) t_s -> 0;
- sdedit t_s/n: the coarse sample noised to level t_s (q(y_t | y_0), fresh normals), then the same DDIM steps.

    python -m lab.refine.sdedit_pilot > lab/refine/sdedit_pilot.txt
"""
import numpy as np

from c2ftp_runtime import Predictor
from lab.common import val_subsets

BUNDLE = "runtime/c2ftp_runtime/bundles/c2ftp-edge"
HORIZONS = (5, 10, 15, 20, 25)  # steps of 0.2 s: 1 .. 5 s
VARIANTS = [("ddpm", 5, 5), ("ddpm", 10, 10), ("ddim", 10, 5), ("ddim", 20, 5), ("ddim", 40, 5),
            ("sdedit", 5, 5), ("sdedit", 10, 5), ("sdedit", 20, 5), ("sdedit", 40, 5)]
CHUNK = 256


def contexts(p: Predictor, s) -> np.ndarray:
    out = []
    for a in range(0, len(s), CHUNK):
        _, feeds = p.graph_feeds(s.hist[a:a + CHUNK], s.nbrs[a:a + CHUNK], s.nbrs_mask[a:a + CHUNK])
        out.append(p.context.run(feeds, check=False)[0])
    return np.concatenate(out)


def run_loop(p: Predictor, y0_m, chi, kind, t_s, n, rng):
    """y0_m [B, K, 25, 2] metres -> refined metres along one schedule."""
    sch = p.scheduler
    ab = sch.alpha_bars
    scale = p.scale
    out = np.empty_like(y0_m)
    if kind == "ddpm":
        ts = sch.timesteps(t_s)
    else:
        ts = np.unique(np.round(np.linspace(0, t_s, n)).astype(int))[::-1]
    for a in range(0, len(y0_m), CHUNK):
        y = (y0_m[a:a + CHUNK] / scale).astype(np.float64)
        c = chi[a:a + CHUNK]
        if kind == "sdedit":
            y = np.sqrt(ab[ts[0]]) * y + np.sqrt(1 - ab[ts[0]]) * rng.standard_normal(y.shape)
        for i, t in enumerate(ts):
            beta = np.full(len(y), sch.betas[t], np.float32)
            (eps,) = p.estimator.run({"y": y.astype(np.float32), "context": c, "beta": beta}, check=False)
            eps = eps.astype(np.float64)
            if kind == "ddpm":
                ca, cb, _ = sch.coefficients(int(t))
                y = ca * y - cb * eps
            else:
                x0 = (y - np.sqrt(1 - ab[t]) * eps) / np.sqrt(ab[t])
                prev = ts[i + 1] if i + 1 < len(ts) else None
                y = x0 if prev is None else np.sqrt(ab[prev]) * x0 + np.sqrt(1 - ab[prev]) * eps
        out[a:a + CHUNK] = (y * scale).astype(np.float32)
    return out


def scores(traj, fut):
    d = np.linalg.norm(traj - fut[:, None], axis=-1)  # [B, K, 25]
    fde = [d[:, :, h - 1].min(1).mean() for h in HORIZONS]
    ade = [d[:, :, :h].mean(2).min(1).mean() for h in HORIZONS]
    return np.array(fde), np.array(ade)


def main():
    p = Predictor(BUNDLE, threads=1)
    w = p.refine_blend[:, None]
    print(f"bundle {BUNDLE} (K {p.k}); ratios refined / its own coarse samples, mean over sampling seeds 0-2;"
          " minFDE at 1 / 2 / 3 / 4 / 5 s, then minADE at 5 s; 'blend' = with the bundle's refine_blend ramp")
    for name, s in val_subsets(10 ** 9).items():
        chi = contexts(p, s)
        acc = {v: [] for v in VARIANTS}
        base = []
        for seed in (0, 1, 2):
            pr = p.predict(s.hist, s.nbrs, s.nbrs_mask, seed=seed, steps=0)
            y0 = pr.coarse_samples
            base.append(scores(y0, s.fut))
            rng = np.random.default_rng(seed)
            for v in VARIANTS:
                r = run_loop(p, y0, chi, *v, rng)
                acc[v].append((scores(r, s.fut), scores(y0 + w * (r - y0), s.fut)))
        bf = np.mean([b[0] for b in base], 0)
        ba = np.mean([b[1] for b in base], 0)
        print(f"\n{name} val, {len(s)} targets; coarse samples minFDE {np.round(bf, 3).tolist()} minADE@5s {ba[-1]:.3f}")
        for v, runs in acc.items():
            raw_f = np.mean([r[0][0] for r in runs], 0) / bf
            raw_a = np.mean([r[0][1][-1] for r in runs]) / ba[-1]
            bl_f = np.mean([r[1][0] for r in runs], 0) / bf
            bl_a = np.mean([r[1][1][-1] for r in runs]) / ba[-1]
            f = lambda x: " ".join(f"{u:.3f}" for u in x)
            print(f"  {v[0]:6s} t_s {v[1]:3d} n {v[2]:2d}: raw {f(raw_f)} | ADE {raw_a:.3f}   blend {f(bl_f)} | ADE {bl_a:.3f}")


if __name__ == "__main__":
    main()
