"""Score stage-3 variants as the runtime runs them: each bundle (its default tau, K 20) on whole
splits, sampling seeds 0-2, refined / its own coarse samples for minFDE at 1-5 s and minADE at
5 s, raw (the plain loop) and through the bundle's blend ramp. Val decides; test is printed beside.

    python -m lab.refine.blend_pilot.score [--steps TAU] NAME=BUNDLE_DIR ... > lab/refine/blend_pilot/results.txt

``--steps``: the reverse steps (default: each bundle's own tau; the fine-stage issue's targets read tau 10).
"""
import sys

import numpy as np

from c2ftp.data.samples import SampleSet
from c2ftp_runtime import Predictor
from lab.common import DOMAINS
from lab.refine.sdedit_pilot import contexts, run_loop, scores

TEST = {"ngsim": "data/metric/test.npz", "commonroad": "data/commonroad/test.npz", "mona": "data/mona/test.npz"}


def main(args):
    steps = None
    if args and args[0] == "--steps":
        steps, args = int(args[1]), args[2:]
    bundles = [a.partition("=")[::2] for a in args]
    print("refined / coarse: minFDE at 1 / 2 / 3 / 4 / 5 s | minADE at 5 s; mean over sampling seeds 0-2"
          + (f"; tau {steps}" if steps else "; each bundle's tau"))
    for split, paths in (("val", DOMAINS), ("test", TEST)):
        for dom, path in paths.items():
            s = SampleSet.load(path)
            print(f"\n{dom} {split} ({len(s)} targets)")
            for name, bdir in bundles:
                p = Predictor(bdir, threads=1, steps=steps)
                w = p.refine_blend[:, None]
                chi = contexts(p, s)
                base, raw, bl = [], [], []
                for seed in (0, 1, 2):
                    y0 = p.predict(s.hist, s.nbrs, s.nbrs_mask, seed=seed, steps=0).coarse_samples
                    r = run_loop(p, y0, chi, "ddpm", p.steps, p.steps, None)
                    base.append(scores(y0, s.fut))
                    raw.append(scores(r, s.fut))
                    bl.append(scores(y0 + w * (r - y0), s.fut))
                bf, ba = np.mean([b[0] for b in base], 0), np.mean([b[1][-1] for b in base])
                f = lambda runs: (" ".join(f"{v:.3f}" for v in np.mean([x[0] for x in runs], 0) / bf)
                                  + f" | {np.mean([x[1][-1] for x in runs]) / ba:.3f}")
                print(f"  {name:10s} raw {f(raw)}   blend {f(bl)}   (coarse minFDE@5s {bf[-1]:.3f})", flush=True)


if __name__ == "__main__":
    main(sys.argv[1:])
