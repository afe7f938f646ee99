"""Metrics JSON and markdown table shared by checkpoint and bundle evaluation (numpy)."""
from __future__ import annotations

import numpy as np

from c2ftp.metrics.trajectory import (constant_velocity, deterministic_report, jerk, maneuver_accuracy,
                                     min_ade_fde, mixture_nll, rmse_by_horizon)
from c2ftp_runtime.featurize import DEFAULT_SPEC
from c2ftp_runtime.sampling import mixture_mean

PAPER_NOTE = ("paper (full NGSIM I-80 + US-101, authors' figures): coarse RMSE 0.32/0.92/1.62/2.44/3.45 m; "
              "refined minADE / minFDE (K = 20) averaged over the horizon 0.79 / 1.09 m, at 5 s 1.45 / 1.36 m")


def build_report(fut, refined, coarse_samples, coarse_mean, hist, steps: int, k: int, vlstm=None,
                 vlstm_note: str | None = None, grid=None, dt_s: float = DEFAULT_SPEC.dt_s,
                 coarse=None, labels=None, wta=None, ctra=None) -> dict:
    """fut [N,25,2]; refined, coarse_samples [N,K,25,2]; coarse_mean [N,25,2]; hist [N,16,2];
    grid: (GridSpec, selection table or None) of the kinematic-grid baseline; coarse: (gauss
    [N,6,25,5], mode probs [N,6]) for the mixture NLL; labels: (lat [N], lon [N]) for the
    maneuver accuracy; wta: the winner-takes-all MLP peer's trajectories [N,K,25,2], or a dict
    {label: [N,K,25,2]} of several training seeds' checkpoints (models "wta_mlp", their mean,
    and "wta_mlp_<label>" each; their spread under "wta_mlp_training_seeds"); ctra: (CtraSpec,
    selection table or None) of the CTRA grid baseline ("ctra_grid").

    "by_motion_class": every model's minADE / minFDE per horizon and miss rate on the
    straight / turning / standing windows (c2ftp.metrics.motion) beside the totals, with the
    class counts and the definitions."""
    from c2ftp.metrics.kinematic_grid import CtraSpec, GridSpec, ctra_grid, kinematic_grid, miss_rate
    ade, fde = min_ade_fde(refined, fut)
    c_ade, c_fde = min_ade_fde(coarse_samples, fut)
    spec, table = grid if grid is not None else (GridSpec(), None)
    grid_samples = kinematic_grid(hist, fut.shape[1], dt_s, spec)
    g_ade, g_fde = min_ade_fde(grid_samples, fut)
    c_spec, c_table = ctra if ctra is not None else (CtraSpec(), None)
    ctra_samples = ctra_grid(hist, fut.shape[1], dt_s, c_spec)
    t_ade, t_fde = min_ade_fde(ctra_samples, fut)
    cv = constant_velocity(hist, fut.shape[1])
    models = {"c2ftp": {"minADE": ade, "minFDE": fde},
              "c2ftp_coarse": {"rmse": rmse_by_horizon(coarse_mean, fut), "minADE": c_ade, "minFDE": c_fde},
              "cv_grid": {"minADE": g_ade, "minFDE": g_fde},
              "ctra_grid": {"minADE": t_ade, "minFDE": t_fde},
              "cv": deterministic_report(cv, fut)}
    trajs = {"c2ftp": refined, "c2ftp_coarse": coarse_samples, "cv_grid": grid_samples, "ctra_grid": ctra_samples,
             "cv": cv}
    if coarse is not None:
        # the mixture's own mean sum_m P(m) mu_m, beside the most probable mode's mean
        models["c2ftp_coarse"]["rmse_mixture"] = rmse_by_horizon(mixture_mean(coarse[0], coarse[1]), fut)
        models["c2ftp_coarse"]["nll"] = mixture_nll(coarse[0], coarse[1], fut)
    if vlstm is not None:
        models["vlstm"] = deterministic_report(vlstm, fut)
        trajs["vlstm"] = vlstm
    out = {"n_samples": int(fut.shape[0]), "steps": int(steps), "k": int(k), "models": models,
           "miss_rate_2m": {"c2ftp": miss_rate(refined, fut), "c2ftp_coarse": miss_rate(coarse_samples, fut),
                            "cv_grid": miss_rate(grid_samples, fut), "ctra_grid": miss_rate(ctra_samples, fut)},
           "cv_grid": {"spec": spec.to_dict(), "chosen_on": "validation split" if table else "default values",
                       "candidates": table},
           "ctra_grid": {"spec": c_spec.to_dict(), "chosen_on": "validation split" if c_table else "default values",
                         "candidates": c_table}}
    out["by_motion_class"] = motion_class_report(trajs, hist, fut, dt_s)
    # roughness (mean |third difference|, m per step^3) of the samples beside the truth's
    out["jerk"] = {"truth": float(jerk(fut).mean()), "c2ftp": float(jerk(refined).mean()),
                   "c2ftp_coarse": float(jerk(coarse_samples).mean())}
    if coarse is not None and labels is not None:
        out["maneuver_accuracy"] = maneuver_accuracy(coarse[1], labels[0], labels[1])
    if wta is not None:
        add_wta(out, wta, fut, hist=hist, dt_s=dt_s)
    if vlstm_note:
        out["notes"] = {"vlstm": vlstm_note}
    return out


def motion_class_report(trajs: dict, hist, fut, dt_s: float = DEFAULT_SPEC.dt_s) -> dict:
    """{"definition", "counts", "models": {name: {class: {n, minADE, minFDE, miss_rate_2m} or None}}}
    of trajectories {name: [N, K, T, 2] or [N, T, 2]} on the windows (hist, fut)."""
    from c2ftp.metrics.motion import DEFINITION, class_counts, class_metrics, motion_classes
    cls = motion_classes(hist, fut, dt_s)
    return {"definition": DEFINITION, "counts": class_counts(cls),
            "models": {name: class_metrics(t, fut, cls) for name, t in trajs.items()}}


def add_wta(report: dict, wta, fut, hist=None, dt_s: float = DEFAULT_SPEC.dt_s) -> None:
    """The WTA MLP peer's minADE / minFDE per horizon and miss rate into ``report`` (in place);
    by motion class too where the report has "by_motion_class" and ``hist`` is given."""
    from c2ftp.metrics.kinematic_grid import miss_rate
    runs = wta if isinstance(wta, dict) else {None: wta}
    if hist is not None and "by_motion_class" in report:
        from c2ftp.metrics.motion import class_metrics, mean_group_metrics, motion_classes
        cls = motion_classes(hist, fut, dt_s)  # the report's own classes (its dt)
        per_cls = {label: class_metrics(smp, fut, cls) for label, smp in runs.items()}
        bm = report["by_motion_class"]["models"]
        bm["wta_mlp"] = mean_group_metrics(list(per_cls.values()))
        if len(runs) > 1:
            bm.update({f"wta_mlp_{label}": p for label, p in per_cls.items()})
    per = {}
    for label, smp in runs.items():
        ade, fde = min_ade_fde(smp, fut)
        per[label] = {"minADE": ade, "minFDE": fde, "miss_rate_2m": miss_rate(smp, fut)}
    vals = {met: np.array([p[met] for p in per.values()]) for met in ("minADE", "minFDE", "miss_rate_2m")}
    report["models"]["wta_mlp"] = {"minADE": vals["minADE"].mean(0).tolist(), "minFDE": vals["minFDE"].mean(0).tolist()}
    report["miss_rate_2m"]["wta_mlp"] = float(vals["miss_rate_2m"].mean())
    if len(per) > 1:
        for label, p in per.items():
            report["models"][f"wta_mlp_{label}"] = {"minADE": p["minADE"], "minFDE": p["minFDE"]}
            report["miss_rate_2m"][f"wta_mlp_{label}"] = p["miss_rate_2m"]
        report["wta_mlp_training_seeds"] = {
            "checkpoints": [str(k) for k in per], **{f"{met}_std": vals[met].std(0).tolist() for met in vals}}


def markdown(report: dict) -> str:
    rows = [f"n = {report['n_samples']}, tau = {report['steps']}, K = {report['k']} (metres)", "",
            "| model | metric | 1 s | 2 s | 3 s | 4 s | 5 s |", "|---|---|---|---|---|---|---|"]
    for name, mets in report["models"].items():
        for met, vals in mets.items():
            rows.append(f"| {name} | {met} | " + " | ".join(f"{v:.3f}" for v in vals) + " |")
    if "miss_rate_2m" in report:
        rows += ["", "miss rate (minFDE at 5 s > 2 m): " + ", ".join(
            f"{m} {v:.3f}" for m, v in report["miss_rate_2m"].items())]
    if "jerk" in report:
        rows += ["jerk, mean |third difference| (m/step^3): " + ", ".join(
            f"{m} {v:.4f}" for m, v in report["jerk"].items())]
    if "by_motion_class" in report:
        rows += ["", motion_class_markdown(report["by_motion_class"])]
    if "maneuver_accuracy" in report:
        rows += ["maneuver accuracy (most probable vs labels): " + ", ".join(
            f"{m} {v:.3f}" for m, v in report["maneuver_accuracy"].items() if v is not None)]
    return "\n".join(rows)


def motion_class_markdown(bmc: dict) -> str:
    """The by-motion-class table: minADE / minFDE at 5 s and the miss rate per model and class."""
    counts = bmc["counts"]
    names = [c for c in counts if counts[c]]
    rows = ["by motion class (c2ftp/metrics/motion.py), " + ", ".join(f"{c} n = {counts[c]}" for c in counts)
            + ": minADE / minFDE at 5 s (m), miss rate", "",
            "| model | " + " | ".join(names) + " |", "|---|" + "---|" * len(names)]
    for model, per in bmc["models"].items():
        cells = [f"{per[c]['minADE'][-1]:.2f} / {per[c]['minFDE'][-1]:.2f}, {per[c]['miss_rate_2m']:.3f}"
                 if per.get(c) else "-" for c in names]
        rows.append(f"| {model} | " + " | ".join(cells) + " |")
    return "\n".join(rows)


def summary_ok(report: dict) -> dict:
    """The acceptance checks: at 5 s refined < coarse samples and < CV, coarse RMSE < CV;
    at every horizon refined minADE / minFDE < the coarse samples' and the coarse mixture
    mean's RMSE <= CV's."""
    m = report["models"]
    every = lambda a, b: bool(np.all(np.asarray(a) < np.asarray(b)))
    extra = {"c2ftp_below_coarse_every_horizon": every(m["c2ftp"]["minADE"], m["c2ftp_coarse"]["minADE"])
             and every(m["c2ftp"]["minFDE"], m["c2ftp_coarse"]["minFDE"])}
    if "rmse_mixture" in m["c2ftp_coarse"]:
        extra["coarse_mixture_rmse_at_most_cv_every_horizon"] = bool(
            np.all(np.asarray(m["c2ftp_coarse"]["rmse_mixture"]) <= np.asarray(m["cv"]["rmse"])))
    return extra | {"c2ftp_minADE_below_coarse": m["c2ftp"]["minADE"][-1] < m["c2ftp_coarse"]["minADE"][-1],
            "c2ftp_minFDE_below_coarse": m["c2ftp"]["minFDE"][-1] < m["c2ftp_coarse"]["minFDE"][-1],
            "c2ftp_minADE_below_cv": m["c2ftp"]["minADE"][-1] < m["cv"]["minADE"][-1],
            "c2ftp_minFDE_below_cv": m["c2ftp"]["minFDE"][-1] < m["cv"]["minFDE"][-1],
            "coarse_rmse_below_cv": m["c2ftp_coarse"]["rmse"][-1] < m["cv"]["rmse"][-1]}


def aggregate_seeds(reports: list[dict], seeds: list[int]) -> dict:
    """One report per sampling seed (same samples) -> their mean per metric and horizon,
    with the per-seed values, std, min and max under "spread" (the deterministic baselines
    have zero spread)."""
    out = dict(reports[0])
    out["seeds"] = list(seeds)
    if "evaluated" in out:  # the seeds are listed above, not the first one's
        out["evaluated"] = {k: v for k, v in out["evaluated"].items() if k != "sampling_seed"}
    out["miss_rate_2m"] = {m: float(np.mean([r["miss_rate_2m"][m] for r in reports])) for m in reports[0]["miss_rate_2m"]}
    out["miss_rate_2m_per_seed"] = {m: [r["miss_rate_2m"][m] for r in reports] for m in reports[0]["miss_rate_2m"]}
    if "jerk" in reports[0]:
        out["jerk"] = {m: float(np.mean([r["jerk"][m] for r in reports])) for m in reports[0]["jerk"]}
    models, spread = {}, {}
    for name, mets in reports[0]["models"].items():
        models[name], spread[name] = {}, {}
        for met in mets:
            vals = np.array([r["models"][name][met] for r in reports])  # [seeds, 5]
            models[name][met] = vals.mean(0).tolist()
            spread[name][met] = {"per_seed": vals.tolist(), "std": vals.std(0).tolist(),
                                 "min": vals.min(0).tolist(), "max": vals.max(0).tolist()}
    out["models"], out["spread"] = models, spread
    if "by_motion_class" in reports[0]:
        from c2ftp.metrics.motion import mean_group_metrics
        first = reports[0]["by_motion_class"]
        out["by_motion_class"] = dict(first, models={
            name: mean_group_metrics([r["by_motion_class"]["models"][name] for r in reports])
            for name in first["models"]})
    return out
