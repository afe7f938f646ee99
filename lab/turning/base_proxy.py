"""How far each kinematic base alone is from the truth on the val splits, by motion class (FDE at 1 s and
5 s, m), and how many windows it moves off constant velocity by more than 0.5 m at 5 s: CV, CTRV with
yaw dead zones 0 / 0.08 / 0.15 / 0.25 rad/s, and a "sustained" CTRV whose yaw rate needs both seconds
of the last two chord pairs to agree. Classes: 0 straight, 1 turning, 2 standing (c2ftp.metrics.motion).
Output: base_proxy.txt.

    python -m lab.turning.base_proxy > lab/turning/base_proxy.txt
"""
import numpy as np
from c2ftp.metrics.motion import motion_classes
from c2ftp_runtime.kinematics import ctra_base, ctra_rollout, yaw_deadzone
from c2ftp_runtime.domain import motion_now

def sustained(h, dz, dt=0.2):
    # yaw rate over each of the last two 1 s chords pairs; only a turn both agree on passes
    n = 5
    p0, p1, p2, p3 = h[:, -1], h[:, -1 - n], h[:, -1 - 2 * n], h[:, -1 - 3 * n]
    def ang(d): return np.arctan2(d[:, 1], d[:, 0])
    def ln(d): return np.hypot(d[:, 0], d[:, 1])
    d1, d0, dm = p0 - p1, p1 - p2, p2 - p3
    w1 = (np.remainder(ang(d1) - ang(d0) + np.pi, 2 * np.pi) - np.pi) / 1.0
    w0 = (np.remainder(ang(d0) - ang(dm) + np.pi, 2 * np.pi) - np.pi) / 1.0
    ok = (ln(d1) >= 1) & (ln(d0) >= 1) & (ln(dm) >= 1)
    w = np.where(ok & (np.sign(w1) == np.sign(w0)), np.sign(w1) * np.minimum(abs(w1), abs(w0)), 0)
    w = yaw_deadzone(np.clip(w, -.6, .6), dz)
    d = h[:, -1] - h[:, -2]
    speed = np.hypot(d[:, 0], d[:, 1]) / dt / np.sinc(w * dt / (2 * np.pi))
    heading = np.arctan2(d[:, 1], d[:, 0]) + w * dt / 2
    return h[:, -1:] + ctra_rollout(speed, heading, np.zeros((len(h), 1)), w[:, None], 25, dt)[:, 0]

def main():
  for dom in ["metric", "commonroad", "mona"]:
      d = np.load(f"data/{dom}/val.npz"); h, f = d["hist"].astype(np.float64), d["fut"]
      cls = motion_classes(h, f)
      names = {c: (cls == c).sum() for c in np.unique(cls)}
      bases = {"cv": ctra_base(h, 25, .2, accel=False, yaw_deadzone_rad_s=10)}
      for dz in (0.0, 0.08, 0.15, 0.25):
          bases[f"ctrv dz{dz}"] = ctra_base(h, 25, .2, accel=False, yaw_deadzone_rad_s=dz)
      for dz in (0.0, 0.08):
          bases[f"sust dz{dz}"] = sustained(h, dz)
      print(dom, names)
      for k, b in bases.items():
          e = np.hypot(*(b[:, -1] - f[:, -1]).T)
          e1 = np.hypot(*(b[:, 4] - f[:, 4]).T)
          row = " ".join(f"{c}: {np.mean(e[cls == c]):6.2f} (1s {np.mean(e1[cls == c]):.2f})" for c in names)
          moved = np.mean(np.hypot(*(b[:, -1] - bases['cv'][:, -1]).T) > 0.5)
          print(f"  {k:12s} {row}  moved>0.5m {moved*100:4.1f}%")


if __name__ == "__main__":
    main()
