"""A track that moves sideways: the study behind c2ftp_runtime/sideways.py.

NGSIM test's "turning" class held windows where 1.8 was 10-24 m off at 5 s: standing cars whose
last second of history moves across the road (a track's position jump) and which then drive off
along it. This prints (1) how many windows of every split move sideways (the last second at least
L m, more than 60 degrees from the heading axis) for a few L, (2) on NGSIM test the turning class
and the sideways windows with the runtime's rule off and on (seeds 0-2) beside the val-tuned CTRA
grid, and draws (3) four sideways windows: history, truth, the samples without and with the rule.

    python -m lab.turning.sideways > lab/turning/sideways.txt     # also lab/turning/sideways.png
"""
import numpy as np

from c2ftp.data.samples import SampleSet
from c2ftp.metrics.kinematic_grid import choose_ctra, ctra_grid
from c2ftp.metrics.motion import motion_classes
from c2ftp_runtime import DEFAULT_BUNDLE, Predictor, SidewaysMix
from c2ftp_runtime.domain import SIDEWAYS_MIN_OFF_RAD, displacement, moves_sideways

DT = 0.2
SPLITS = {"ngsim": "data/metric", "commonroad": "data/commonroad", "mona": "data/mona"}


def sideways_at(hist, min_m):
    d = displacement(hist.astype(np.float64), -1, 5)
    return (np.hypot(d[:, 0], d[:, 1]) >= min_m) & (np.abs(d[:, 0]) > np.tan(SIDEWAYS_MIN_OFF_RAD) * np.abs(d[:, 1]))


def fde(traj, fut):
    return np.linalg.norm(traj[:, :, -1] - fut[:, None, -1], axis=-1).min(1)


def main():
    print("windows moving sideways (last second >= L m, > 60 deg from the heading axis)")
    print("split".ljust(20) + "".join(f"L={m:<6}" for m in (0.3, 0.4, 0.5, 1.0)) + "windows")
    for name, d in SPLITS.items():
        for split in ("train", "val", "test"):
            h = SampleSet.load(f"{d}/{split}.npz").hist
            print(f"{name} {split}".ljust(20) + "".join(f"{int(sideways_at(h, m).sum()):<8d}" for m in (0.3, 0.4, 0.5, 1.0))
                  + f"{len(h)}")
    val, s = SampleSet.load("data/metric/val.npz"), SampleSet.load("data/metric/test.npz")
    cls, side = motion_classes(s.hist, s.fut, DT), moves_sideways(s.hist, DT)
    sel = np.flatnonzero(side | (cls == 1))
    ss, c, f = s.subset(sel), cls[sel], side[sel]
    grid = fde(ctra_grid(ss.hist, 25, DT, choose_ctra(val.hist, val.fut, DT)[0]), ss.fut)
    runs = {"1.8, rule off": Predictor(DEFAULT_BUNDLE, threads=1, sideways_mix=SidewaysMix.off()),
            "1.8 (sideways.py)": Predictor(DEFAULT_BUNDLE, threads=1)}
    out = {n: [p.predict(ss.hist, ss.nbrs, ss.nbrs_mask, seed=k) for k in (0, 1, 2)] for n, p in runs.items()}
    print(f"\nNGSIM test: turning {int((c == 1).sum())} windows, sideways {int(f.sum())} "
          f"({int((f & (c == 1)).sum())} of them turning, {int((f & (c == 0)).sum())} straight); "
          "minFDE@5s m / MR@2m, mean of seeds 0-2 (each seed's minFDE)")
    groups = {"turning": c == 1, "sideways": f, "turning, not sideways": (c == 1) & ~f}
    print("".ljust(22) + "".join(f"{g:>34s}" for g in groups))
    for n, ps in out.items():
        es = [fde(p.trajectories, ss.fut) for p in ps]
        e = np.mean(es, 0)
        print(n.ljust(22) + "".join(f"{e[m].mean():8.2f} / {np.mean(e[m] > 2) * 100:4.1f} % ({', '.join(f'{x[m].mean():.2f}' for x in es)})".rjust(34)
                                    for m in groups.values()))
    print("CTRA grid (val-tuned)".ljust(22) + "".join(f"{grid[m].mean():8.2f} / {np.mean(grid[m] > 2) * 100:4.1f} %".ljust(20).rjust(34)
                                                      for m in groups.values()))
    plot(ss, np.flatnonzero(f), out)


def plot(ss, idx, out):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    pick = idx[np.linspace(0, idx.size - 1, 4).astype(int)]
    fig, axes = plt.subplots(2, 4, figsize=(14, 7), sharey="row")
    for row, (n, ps) in enumerate(out.items()):
        for ax, i in zip(axes[row], pick):
            t = ps[0].trajectories[i]
            for j, tr in enumerate(t):
                ax.plot(tr[:, 0], tr[:, 1], color="tab:orange" if j >= t.shape[0] - int(ps[0].kinematic[i]) else "tab:blue",
                        lw=0.8, alpha=0.7)
            ax.plot(ss.hist[i, :, 0], ss.hist[i, :, 1], "k.-", lw=1, ms=3, label="history")
            ax.plot(ss.fut[i, :, 0], ss.fut[i, :, 1], "g-", lw=2, label="truth")
            ax.set_title(f"{n}: window {i}", fontsize=9)
            ax.set_xlabel("x (m, across)")
            ax.set_aspect("equal", adjustable="datalim")
    axes[0, 0].set_ylabel("y (m, along the heading)")
    axes[1, 0].set_ylabel("y (m, along the heading)")
    axes[0, 0].legend(fontsize=8)
    fig.suptitle("NGSIM test, tracks moving sideways: the model's samples (blue), the rule's along the heading (orange)")
    fig.tight_layout()
    fig.savefig("lab/turning/sideways.png", dpi=90)


if __name__ == "__main__":
    main()
