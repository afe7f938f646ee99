"""Turn-ahead hypotheses pilot: does a share of K given to fixed turn rates (a turn that has not
begun in the history: the turning class is mostly those) buy turning minFDE without costing the
straight roads? The shipped bundle (runtime Predictor, its default tau, K 20, sampling seeds
0-2) on the whole val splits; for moving targets the m samples before the bundle's own
kinematic ones (turns.py) become CTRA rollouts at omega in +-w (absolute, along the motion) and
acceleration a, optionally only below a speed. Beside them the tuned CTRA grid (choose_ctra on
the same split), and what the best of many kinematic hypotheses reaches on MONA's turning windows. Output: ahead_pilot.txt (minFDE@5s by motion class, and MR).

    python -m lab.turning.ahead_pilot > lab/turning/ahead_pilot.txt
"""
import numpy as np

from c2ftp.metrics.kinematic_grid import CtraSpec, choose_ctra, ctra_grid
from c2ftp.metrics.motion import motion_classes
from c2ftp_runtime import Predictor
from c2ftp_runtime.domain import MOVING_MPS, motion_now
from c2ftp_runtime.kinematics import ctra_rollout, ctra_state
from lab.common import DOMAINS, val_subsets

DT = 0.2
CLASSES = {0: "straight", 1: "turning", 2: "standing"}
# (m samples, |omega| set rad/s, accel m/s^2, max speed m/s or None)
VARIANTS = [(0, (), 0.0, None), (2, (0.3,), -1.0, None), (4, (0.2, 0.4), -1.0, None),
            (4, (0.2, 0.4), -1.0, 12.0), (6, (0.15, 0.3, 0.5), -1.0, None), (6, (0.15, 0.3, 0.5), -1.0, 12.0),
            (4, (0.25, 0.5), -1.5, 12.0)]


def ahead(traj, kin, hist, m, omegas, accel, vmax):
    if m == 0:
        return traj
    b, k, tf, _ = traj.shape
    mo = motion_now(hist.astype(np.float64), DT)
    pick = mo["speed"] >= MOVING_MPS
    if vmax is not None:
        pick &= mo["speed"] <= vmax
    idx = np.flatnonzero(pick)
    om = np.array([s * w for w in omegas for s in (1, -1)])[np.arange(m) % (2 * len(omegas))]
    om = np.broadcast_to(om, (idx.size, m))
    acc = np.full_like(om, accel)
    speed, heading = ctra_state(hist[idx].astype(np.float64), DT, acc, om, "motion")
    roll = ctra_rollout(speed.reshape(-1), heading.reshape(-1), acc.reshape(-1, 1), om.reshape(-1, 1), tf, DT)
    roll = roll.reshape(idx.size, m, tf, 2).astype(traj.dtype)
    out = traj.copy()
    for j, i in enumerate(idx):
        end = k - kin[i]
        out[i, end - m:end] = roll[j]
    return out


def fde(traj, fut):
    return np.linalg.norm(traj[:, :, -1] - fut[:, None, -1], axis=-1).min(1)


def oracles(s):
    """MONA's turning windows: when do they turn, and what would the best of many kinematic
    hypotheses reach (a dense CTRA grid; straight-then-turn rollouts that begin to turn t0 s ahead)."""
    cls = motion_classes(s.hist, s.fut, DT)
    h, f = s.hist[cls == 1].astype(np.float64), s.fut[cls == 1]
    mo = motion_now(h, DT)
    print(f"\nmona val turning windows ({len(h)}): speed now p10/50/90 {np.percentile(mo['speed'], [10, 50, 90]).round(1)} m/s, "
          f"|yaw rate now| p50/90 {np.percentile(np.abs(mo['yaw_rate']), [50, 90]).round(3)} rad/s")
    d = np.diff(np.concatenate([np.zeros((len(f), 1, 2)), f], 1), axis=1)
    ang = np.unwrap(np.arctan2(d[..., 1], d[..., 0]), axis=1)
    per_s = np.abs(np.diff(np.concatenate([np.full((len(f), 1), np.pi / 2), ang[:, 4::5]], 1), axis=1)).mean(0)
    print("  mean |heading change| in future second 1..5 (rad):", per_s.round(3))
    dense = CtraSpec(tuple(np.linspace(-3, 2, 11)), tuple(np.linspace(-0.6, 0.6, 25)))
    e = fde(ctra_grid(h, 25, DT, dense), f)
    print(f"  dense CTRA grid (11 accels x 25 turn rates = 275 samples): minFDE@5s {e.mean():.2f} m, MR {np.mean(e > 2) * 100:.0f} %")
    tt = DT * np.arange(1, 26)
    c = h[:, -1] - h[:, -1 - 5]
    th0 = np.arctan2(c[:, 1], c[:, 0])[:, None]
    best = np.full(len(h), np.inf)
    for t0 in (0.0, 1.0, 2.0, 3.0):
        for a in np.linspace(-3, 2, 11):
            sp = np.maximum(mo["speed"][:, None] + a * tt, 0) * DT
            for w in np.linspace(-0.8, 0.8, 33):
                th = th0 + w * np.maximum(tt - t0, 0)
                end = np.stack([(sp * np.cos(th)).sum(1), (sp * np.sin(th)).sum(1)], -1)
                best = np.minimum(best, np.linalg.norm(end - f[:, -1], axis=-1))
    print(f"  turn-later oracle (turn begins t0 in 0..3 s x 11 accels x 33 turn rates = 1,452): minFDE@5s "
          f"{best.mean():.2f} m, MR {np.mean(best > 2) * 100:.0f} %")


def main():
    sets = val_subsets(10 ** 9)
    pred = Predictor("runtime/c2ftp_runtime/bundles/c2ftp-edge", threads=1)
    for name, s in sets.items():
        cls = motion_classes(s.hist, s.fut, DT)
        grid = ctra_grid(s.hist, 25, DT, choose_ctra(s.hist, s.fut, DT)[0])
        g = fde(grid, s.fut)
        rows = {v: [] for v in VARIANTS}
        for seed in (0, 1, 2):
            p = pred.predict(s.hist, s.nbrs, s.nbrs_mask, seed=seed)
            for v in VARIANTS:
                rows[v].append(fde(ahead(p.trajectories, p.kinematic, s.hist, *v), s.fut))
        counts = {CLASSES[c]: int((cls == c).sum()) for c in CLASSES}
        print(f"\n{name} val ({DOMAINS[name]}), windows {counts}; cells: minFDE@5s m / MR@2m, mean of seeds 0-2")
        head = "variant (m, |omega|, a, vmax)".ljust(38) + "".join(f"{CLASSES[c]:>20s}" for c in CLASSES) + "       all"
        print(head)
        line = lambda e: "".join((f"{e[cls == c].mean():9.3f} / {np.mean(e[cls == c] > 2) * 100:4.1f} %  "
                                  if (cls == c).any() else " " * 20) for c in CLASSES) + f"{e.mean():9.3f}"
        print("tuned CTRA grid".ljust(38) + line(g))
        for v, es in rows.items():
            print(str(v).ljust(38) + line(np.mean(es, axis=0)))
    oracles(sets["mona"])


if __name__ == "__main__":
    main()
