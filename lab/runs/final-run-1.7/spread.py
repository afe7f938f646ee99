"""pilot: the coarse Gaussians' sigmas scaled by S before sampling (then the run's own refinement),
on 1.6's validation subsets, tau 10, seed 0: python runs/r20/spread.py RUN S1,S2,..."""
import sys
import numpy as np
import torch
from lab.common import DOMAINS
from c2ftp.data.samples import SampleSet
from c2ftp.evaluation.cli import model_inputs
from c2ftp.metrics.kinematic_grid import miss_rate
from c2ftp.metrics.trajectory import jerk, min_ade_fde
from c2ftp.training.checkpoint import load_run
from c2ftp_runtime.sampling import draw_samples
from c2ftp.evaluation.cli import CHECKPOINT_PLACEMENT, CHECKPOINT_NOISE
run, scales = sys.argv[1], [float(x) for x in sys.argv[2].split(",")]
coarse, den, _ = load_run(run)
for name, path in DOMAINS.items():
    s = SampleSet.load(path)
    keep = np.sort(np.random.default_rng(0).choice(len(s), 3000, replace=False)) if 3000 < len(s) else np.arange(len(s))
    s = s.subset(keep)
    h, nb, m = (torch.from_numpy(x) for x in model_inputs(s))
    out = {sc: ([], []) for sc in scales}
    with torch.no_grad():
        for a in range(0, len(s), 500):
            hh, nn_, mm = h[a:a + 500], nb[a:a + 500], m[a:a + 500]
            g, pl, plo = coarse(hh, nn_, mm)
            pr = coarse.mode_probs(pl, plo).numpy()
            ctx = den.context(hh, nn_, mm)
            for sc in scales:
                gs = g.numpy().copy(); gs[..., 2:4] *= sc
                smp = draw_samples(gs, pr, 20, CHECKPOINT_PLACEMENT, CHECKPOINT_NOISE, 0, first_target=a)
                out[sc][0].append(smp); out[sc][1].append(den.refine(torch.from_numpy(smp), ctx, 10).numpy())
    for sc in scales:
        smp, ref = np.concatenate(out[sc][0]), np.concatenate(out[sc][1])
        ca, cf = min_ade_fde(smp, s.fut); ra, rf = min_ade_fde(ref, s.fut)
        print(f"{run} {name} sigma x {sc}: coarse {ca[-1]:.3f} / {cf[-1]:.3f} / {100*miss_rate(smp, s.fut):.1f} %  "
              f"refined {ra[-1]:.3f} / {rf[-1]:.3f} / {100*miss_rate(ref, s.fut):.1f} %  jerk {float(jerk(ref).mean()):.4f}", flush=True)
