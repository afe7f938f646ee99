"""Case-study figure: history, ground truth, the K refined samples, the coarse mean."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from c2ftp.io import write_png


def case_study(path: Path, hist, fut, refined, coarse_mean, title: str = "", n: int = 4, nbrs=None,
               nbrs_mask=None) -> None:
    """The first n targets side by side (target frame, metres; hist [N, 16, 2], fut and
    coarse_mean [N, 25, 2], refined [N, K, 25, 2], nbrs [N, 39, 16, 2]) -> a PNG at path."""
    write_png(case_study_figure(hist, fut, refined, coarse_mean, title, n, nbrs, nbrs_mask), path, dpi=100)


def case_study_figure(hist, fut, refined, coarse_mean, title: str = "", n: int = 4, nbrs=None, nbrs_mask=None):
    """case_study's matplotlib figure (the caller closes it)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    n = min(n, hist.shape[0])
    fig, axes = plt.subplots(1, n, figsize=(3.2 * n, 6), squeeze=False)
    for i, ax in enumerate(axes[0]):
        if nbrs is not None:
            for c in np.flatnonzero(nbrs_mask[i]):
                ax.plot(nbrs[i, c, :, 0], nbrs[i, c, :, 1], color="0.7", lw=1)
                ax.plot(nbrs[i, c, -1, 0], nbrs[i, c, -1, 1], "s", color="0.6", ms=4)
        for k in range(refined.shape[1]):
            ax.plot(refined[i, k, :, 0], refined[i, k, :, 1], color="tab:orange", alpha=0.35, lw=1,
                    label="refined samples (K)" if k == 0 else None)
        ax.plot(hist[i, :, 0], hist[i, :, 1], "k.-", label="history (3 s)")
        ax.plot(fut[i, :, 0], fut[i, :, 1], "g.-", label="ground truth (5 s)")
        ax.plot(coarse_mean[i, :, 0], coarse_mean[i, :, 1], "b--", label="coarse mean")
        ax.set_xlabel("lateral x (m)")
        if i == 0:
            ax.set_ylabel("longitudinal y (m)")
        ax.set_xlim(-6, 6)
        ax.grid(alpha=0.3)
    axes[0][0].legend(loc="upper left", fontsize=7)
    fig.suptitle(title or "C2F-TP predictions (target frame)")
    fig.tight_layout()
    return fig


def pick_cases(fut, n: int = 4, seed: int = 0):
    """A few test cases, preferring ones with lateral motion (more telling)."""
    lat = np.abs(fut[:, -1, 0])
    order = np.argsort(-lat)
    pool = order[: max(n * 10, n)]
    rng = np.random.default_rng(seed)
    return np.sort(rng.choice(pool, size=min(n, pool.size), replace=False))
