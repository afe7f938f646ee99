"""Spread over training seeds: models/edge/eval_*.json (seed 0, the shipped model) beside
runs/seed{1,2}/eval_*.json (the coarse + joint stages retrained with --seed 1 / 2, the shipped
denoiser copied in, exported and evaluated with `c2ftp evaluate --seed 0`) -> models/edge/training_seeds.json."""
import json, numpy as np
out = {"what": "spread over training seeds of the coarse + joint stages (the shipped denoiser shared); "
               "test splits, runtime, tau 10, K 20, sampling seed 0; seed 0 = the shipped model",
       "domains": {}}
for name in ["ngsim_metric", "commonroad", "mona"]:
    rows = []
    for sd in [0, 1, 2]:
        f = f"models/edge/eval_{name}.json" if sd == 0 else f"runs/seed{sd}/eval_{name}.json"
        try:
            r = json.load(open(f))
        except FileNotFoundError:
            continue
        if sd == 0:  # the 3-sampling-seed JSON: take sampling seed 0's values
            sp = r["spread"]
            vals = dict(minADE5=sp["c2ftp"]["minADE"]["per_seed"][0][-1], minFDE5=sp["c2ftp"]["minFDE"]["per_seed"][0][-1],
                        MR=r["miss_rate_2m_per_seed"]["c2ftp"][0])
        else:
            vals = dict(minADE5=r["models"]["c2ftp"]["minADE"][-1], minFDE5=r["models"]["c2ftp"]["minFDE"][-1],
                        MR=r["miss_rate_2m"]["c2ftp"])
        vals["rmse_mixture"] = r["models"]["c2ftp_coarse"]["rmse_mixture"]
        vals["cv_rmse"] = r["models"]["cv"]["rmse"]
        vals["seed"] = sd
        rows.append(vals)
    agg = {k: {"mean": float(np.mean([v[k] for v in rows])), "std": float(np.std([v[k] for v in rows])),
               "min": float(np.min([v[k] for v in rows])), "max": float(np.max([v[k] for v in rows]))}
           for k in ["minADE5", "minFDE5", "MR"]}
    out["domains"][name] = {"per_seed": rows, "summary": agg}
    print(name, len(rows), {k: f"{v['mean']:.3f} +- {v['std']:.3f} ({v['min']:.3f}-{v['max']:.3f})" for k, v in agg.items()})
    for v in rows:
        print("   seed", v["seed"], "mix/cv", " ".join(f"{a / c:.3f}" for a, c in zip(v["rmse_mixture"], v["cv_rmse"])))
json.dump(out, open("models/edge/training_seeds.json", "w"), indent=1)
