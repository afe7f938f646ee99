"""README accuracy tables from `c2ftp evaluate --seeds ... --json` files: one block per
test split, the shipped models and every baseline on the same samples.

    python benchmarks/accuracy_table.py "NGSIM US-101" edge=models/edge/eval_ngsim_metric.json \
        "US-101 only"=lab/runs/edge-us101-only/eval_ngsim_metric.json \
        "previous (1.2)"=models/edge/baseline_1_2_eval_ngsim_metric.json

The RMSE column is the coarse mixture mean's (sum_m P(m) mu_m) at 1-5 s, or the most
probable mode's mean where a JSON predates the mixture mean.
"""
from __future__ import annotations

import json
import sys


def fmt(v):
    return " / ".join(f"{x:.2f}" for x in v[:-1]) + f" / **{v[-1]:.3f}**"


def spread(rep, model, metric):
    s = rep.get("spread", {}).get(model, {}).get(metric)
    if not s:
        return ""
    return f" ({s['min'][-1]:.3f}-{s['max'][-1]:.3f})"


def rmse(vals):
    return " / ".join(f"{x:.2f}" for x in vals)


def point(coarse: dict) -> str:
    if "rmse_mixture" in coarse:
        return rmse(coarse["rmse_mixture"]) + " (mixture mean)"
    return rmse(coarse["rmse"]) + " (top mode's mean)"


def rows(split: str, entries: list[tuple[str, dict]]) -> list[str]:
    out = []
    first = entries[0][1]
    n = first["n_samples"]
    label = f"{split} (n = {n:,})"
    for name, rep in entries:
        m, mr = rep["models"], rep["miss_rate_2m"]
        c = m["c2ftp"]
        out.append(f"| {label} | **C2F-TP {name}** | {fmt(c['minADE'])}{spread(rep, 'c2ftp', 'minADE')} | "
                   f"{c['minFDE'][-1]:.3f}{spread(rep, 'c2ftp', 'minFDE')} | {100 * mr['c2ftp']:.1f} % | "
                   f"{point(m['c2ftp_coarse'])} |")
        label = ""
        cs = m["c2ftp_coarse"]
        out.append(f"| | {name}: coarse samples | {fmt(cs['minADE'])} | {cs['minFDE'][-1]:.3f} | "
                   f"{100 * mr['c2ftp_coarse']:.1f} % | |")
    g, cv = first["models"]["cv_grid"], first["models"]["cv"]
    out.append(f"| | kinematic grid, 20 samples | {fmt(g['minADE'])} | {g['minFDE'][-1]:.3f} | "
               f"{100 * first['miss_rate_2m']['cv_grid']:.1f} % | |")
    out.append(f"| | constant velocity | {fmt(cv['minADE'])} | {cv['minFDE'][-1]:.3f} | | "
               f"{rmse(cv['rmse'])} |")
    if "vlstm" in first["models"]:
        v = first["models"]["vlstm"]
        out.append(f"| | vanilla LSTM | {fmt(v['minADE'])} | {v['minFDE'][-1]:.3f} | | "
                   f"{rmse(v['rmse'])} |")
    return out


def main(argv) -> int:
    if len(argv) < 2:
        print(__doc__, file=sys.stderr)
        return 2
    split, pairs = argv[0], [a.partition("=") for a in argv[1:]]
    entries = [(name, json.load(open(path))) for name, _, path in pairs]
    ns = {rep["n_samples"] for _, rep in entries}
    if len(ns) != 1:
        print(f"the files cover different sample counts {sorted(ns)}: not the same split", file=sys.stderr)
        return 2
    print("\n".join(rows(split, entries)))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
