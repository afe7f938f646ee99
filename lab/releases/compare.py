"""Two releases' `c2ftp evaluate` JSONs side by side, per test split: minADE / minFDE at 1-5 s of
the refined and the coarse samples, their ratio (refined / coarse), the miss rate, jerk, and
minFDE at 5 s by motion class, with the new / old ratio.

    python lab/releases/compare.py NEW_DIR OLD_DIR   # each holding eval_{ngsim_metric,commonroad,mona}.json
"""
from __future__ import annotations

import json
import sys
from pathlib import Path

SPLITS = ("ngsim_metric", "commonroad", "mona")


def row(v):
    return " / ".join(f"{x:.3f}" for x in v)


def main(new: str, old: str) -> None:
    for sp in SPLITS:
        a = json.loads((Path(new) / f"eval_{sp}.json").read_text())
        b = json.loads((Path(old) / f"eval_{sp}.json").read_text())
        print(f"## {sp} ({a['n_samples']} targets)")
        for name, r in (("new", a), ("old", b)):
            m = r["models"]
            for key in ("c2ftp", "c2ftp_coarse"):
                print(f"{name} {key:13s} ADE {row(m[key]['minADE'])} | FDE {row(m[key]['minFDE'])} | "
                      f"MR {r['miss_rate_2m'][key]:.3f} jerk {r['jerk'][key]:.4f}")
            ratio_a = [x / y for x, y in zip(m["c2ftp"]["minADE"], m["c2ftp_coarse"]["minADE"])]
            ratio_f = [x / y for x, y in zip(m["c2ftp"]["minFDE"], m["c2ftp_coarse"]["minFDE"])]
            print(f"{name} refined/coarse ADE {row(ratio_a)} | FDE {row(ratio_f)}")
        na, nb = a["models"]["c2ftp"], b["models"]["c2ftp"]
        print(f"new/old ADE {row([x / y for x, y in zip(na['minADE'], nb['minADE'])])} | "
              f"FDE {row([x / y for x, y in zip(na['minFDE'], nb['minFDE'])])}")
        for cls, n in a["by_motion_class"]["counts"].items():
            cells = []
            for key in ("c2ftp", "c2ftp_coarse", "ctra_grid", "cv_grid", "wta_mlp"):
                va = a["by_motion_class"]["models"].get(key, {}).get(cls)
                vb = b["by_motion_class"]["models"].get(key, {}).get(cls)
                if va:
                    cells.append(f"{key} {va['minFDE'][-1]:.3f}" + (f" (old {vb['minFDE'][-1]:.3f})" if vb else ""))
            print(f"  {cls} ({n}): " + ", ".join(cells))
        print()


if __name__ == "__main__":
    main(*sys.argv[1:3])
