"""Turn rollouts of another shape, on the synthetic turning set (c2ftp/data/turning.py): would the
shipped turn samples (turns.py: the yaw rate now x 1 / 0.5 / 1.5, accelerations -1 / 0, 4 of 20)
do better on junction turns (turn90 / uturn, which end) with a yaw rate that decays (exp(-t /
decay_s)), or with tighter multiples? The bundle's samples at seed 0, the turn samples replaced.
Result (turn_shapes.txt): decaying is worse everywhere (the circles most, the turns begun 1 s
before too); tighter multiples gain 1-3 % (8.71 -> 8.59 m on the turning windows). Neither was
worth a new manifest entry: the junction turns the fixed turn-rate grid catches have not begun
in the history, where no rule of the history fires.

    python -m lab.turning.turn_shapes > lab/turning/turn_shapes.txt
"""
import numpy as np
from c2ftp.data.turning import turning_set
from c2ftp.metrics.motion import motion_classes
from c2ftp_runtime import DEFAULT_BUNDLE, Predictor
from c2ftp_runtime.turns import turning
from c2ftp_runtime.kinematics import ctra_state
DT=0.2
s, meta = turning_set()
p = Predictor(DEFAULT_BUNDLE, threads=1)
mix = p.manifest.turns; print(mix)
out = p.predict(s.hist, s.nbrs, s.nbrs_mask, seed=0)
tr, yaw = turning(s.hist, mix, DT)
cls = motion_classes(s.hist, s.fut, DT)
def fde(t, f): return np.linalg.norm(t[:, :, -1] - f[:, None, -1], axis=-1).min(1)

def roll_decay(hist, acc, om, tf, decay_s):
    speed, heading = ctra_state(hist.astype(np.float64), DT, acc, om, "motion")  # [N, n]
    t = DT*np.arange(tf+1)
    w = om[..., None] * (np.exp(-t/decay_s) if decay_s else np.ones_like(t))  # yaw rate over time
    v = np.maximum(speed[..., None] + acc[..., None]*t, 0)
    th = heading[..., None] + np.concatenate([np.zeros(w.shape[:-1]+(1,)), np.cumsum((w[...,:-1]+w[...,1:])/2*DT, -1)], -1)
    vm = (v[..., :-1]+v[..., 1:])/2; thm = (th[..., :-1]+th[..., 1:])/2
    return np.stack([np.cumsum(vm*DT*np.cos(thm), -1), np.cumsum(vm*DT*np.sin(thm), -1)], -1)
k = 20; n = int(round(k*mix.share)); a, sc = mix.pairs(); j = np.arange(n) % a.size
idx = np.flatnonzero(tr)
print("fired", idx.size, "of", len(s), "kinds", np.unique(meta["kind"][idx], return_counts=True))
base = fde(out.trajectories, s.fut)


def report(label, accels, scales, decay):
    """The bundle's samples with the fired targets' turn samples as (accels x scales) rollouts."""
    a2, sc2 = np.repeat(np.asarray(accels), len(scales)), np.tile(np.asarray(scales), len(accels))
    j2 = np.arange(n) % a2.size
    t = out.trajectories.copy()
    t[idx, k - n:] = roll_decay(s.hist[idx], np.broadcast_to(a2[j2], (idx.size, n)), yaw[idx, None] * sc2[j2][None],
                                25, decay)
    e = fde(t, s.fut)
    line = f"{label}: all turning {e[cls == 1].mean():.2f} (shipped {base[cls == 1].mean():.2f})"
    for kind in ("circle", "turn90", "uturn"):
        line += f" | {kind} {e[meta['kind'] == kind].mean():.2f}"
    for off in (-1.0, 0.0):
        line += f" | off {off} {e[np.isin(meta['kind'], ['turn90', 'uturn']) & (meta['offset_s'] == off)].mean():.2f}"
    print(line)


for decay in (None, 3.0, 2.0, 1.5, 1.0):
    report(f"decay {decay}", mix.accels, mix.omega_scales, decay)
print("omega scales")
for scales in ((1.0, 0.5, 1.5), (1.0, 1.5, 2.0), (1.0, 2.0, 3.0), (1.0, 1.5, 2.5)):
    report(f"scales {scales}", mix.accels, scales, None)
