"""Turning benchmark: the shipped bundle (through the runtime Predictor) beside constant
velocity, the kinematic grid and the CTRA grid, by motion class (c2ftp/metrics/motion.py:
straight / turning / standing) on each prepared test split, and on the synthetic turning
scenes known by construction (c2ftp/data/turning.py: circles, 90-degree turns, U-turns).

The grid and the CTRA grid are tuned on each split's validation split (choose_grid /
choose_ctra, the mechanism of `c2ftp evaluate --grid-val`); the synthetic scenes are urban
and use MONA's. Beside them the issue's fixed CTRA grid (ctra_issue) and one tuned on the
val split's turning windows only (ctra_turning). The bundle runs at tau = 10, K = 20,
sampling seeds 0, 1, 2 (their mean; each seed's minFDE at 5 s and miss rate in the JSON).
The MONA turning windows (the turning class of data/mona/test.npz) are the real turning
test set. Beside each table: how many windows c2ftp_runtime.domain.domain_flags marks as
outside the training domain.

    python benchmarks/turning.py            # whole test splits
    python benchmarks/turning.py --max-samples 2000   # a seeded subset per split (rng 0)
    python benchmarks/turning.py --lane-paths ../shared/data/mona/east   # MONA also with its map's lanes

Writes benchmarks/results/turning.json, turning.md and turning.png (a few turning cases:
history, truth, the bundle's samples (seed 0) and the issue's fixed CTRA grid).
"""
from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from c2ftp.data.samples import SampleSet
from c2ftp.data.turning import turning_set
from c2ftp.evaluation.cli import predict_bundle
from c2ftp.evaluation.scene_lanes import window_lane_paths
from c2ftp.evaluation.turn_mix import bent_copy
from c2ftp.metrics.kinematic_grid import CtraSpec, choose_ctra, choose_grid, ctra_grid, kinematic_grid
from c2ftp.metrics.motion import CLASSES, DEFINITION, class_counts, group_metrics, mean_group_metrics, motion_classes
from c2ftp.metrics.trajectory import constant_velocity
from c2ftp_runtime.domain import MOVING_MPS, domain_flags, motion_now
from c2ftp_runtime.featurize import DEFAULT_SPEC
from c2ftp_runtime.io import atomic_write_json

ROOT = Path(__file__).resolve().parents[1]
BUNDLE = ROOT / "runtime/c2ftp_runtime/bundles/c2ftp-edge"
DATA_ROOT = ROOT  # the prepared splits below it
SPLITS = {"ngsim_us101": "data/metric", "commonroad": "data/commonroad", "mona": "data/mona"}
GRIDS = ("cv", "cv_grid", "ctra_grid", "ctra_issue", "ctra_turning")
MODELS = ("c2ftp",) + GRIDS  # with --baseline: "c2ftp_baseline" after "c2ftp"
DT = DEFAULT_SPEC.dt_s


def score(s: SampleSet, groups: dict, specs: dict, seeds, threads, bundles=None, lane_paths=None) -> tuple[dict, dict]:
    """Every model's metrics over ``groups`` (``bundles`` {label: bundle dir}, each at its own
    default tau; default the shipped one as "c2ftp"); also seed 0's trajectories and the CTRA grid's.
    ``lane_paths`` (per window, scene_lanes.window_lane_paths): the first bundle once more with
    them, as "c2ftp_lanes"."""
    bundles = dict(bundles or {"c2ftp": BUNDLE})
    with_lanes = {}
    if lane_paths is not None:
        with_lanes = {"c2ftp_lanes": next(iter(bundles.values()))}
    nfut = s.fut.shape[1]
    trajs = {"cv": constant_velocity(s.hist, nfut), "cv_grid": kinematic_grid(s.hist, nfut, DT, specs["cv_grid"]),
             **{m: ctra_grid(s.hist, nfut, DT, specs[m]) for m in ("ctra_grid", "ctra_issue", "ctra_turning")}}
    out = {name: group_metrics(t, s.fut, groups) for name, t in trajs.items()}
    keep = {"ctra_issue": trajs["ctra_issue"]}
    for label, bundle in {**bundles, **with_lanes}.items():
        runs = []
        for sd in seeds:
            refined = predict_bundle(str(bundle), s, steps=None, k=20, seed=sd, show=False, threads=threads,
                                     plausibility=False,  # bent scenes: neighbours off their cells
                                     lane_paths=lane_paths if label in with_lanes else None)["refined"]
            runs.append(group_metrics(refined, s.fut, groups))
            if sd == seeds[0]:
                keep[label] = refined
        out[label] = mean_group_metrics(runs)
    return {m: out[m] for m in tuple(bundles) + tuple(with_lanes) + GRIDS}, keep


def tuned_specs(val: SampleSet) -> dict:
    """cv_grid and ctra_grid tuned on the whole validation split (as `c2ftp evaluate --grid-val`);
    ctra_issue: the issue's fixed grid (a in {-2, -1, 0, 1} x omega in {0, +-0.2, +-0.4}, absolute,
    from the motion); ctra_turning: the CTRA candidates tuned on the split's turning windows
    only (the ceiling of a turn-specialised grid; the default grid where val has none)."""
    out = {"cv_grid": choose_grid(val.hist, val.fut, DT)[0], "ctra_grid": choose_ctra(val.hist, val.fut, DT)[0],
           "ctra_issue": CtraSpec()}
    turn = motion_classes(val.hist, val.fut, DT) == 1
    out["ctra_turning"] = choose_ctra(val.hist[turn], val.fut[turn], DT)[0] if turn.sum() >= 10 else CtraSpec()
    return out


def subset(s: SampleSet, n: int | None) -> SampleSet:
    if n is None or len(s) <= n:
        return s
    return s.subset(np.sort(np.random.default_rng(0).choice(len(s), n, replace=False)))


def class_groups(s: SampleSet) -> tuple[dict, np.ndarray]:
    """all, each motion class, and the turning windows split by their speed now (the lane paths'
    moving gate, c2ftp_runtime.domain.MOVING_MPS: a car pulling away from a stop line into a turn
    is below it)."""
    cls = motion_classes(s.hist, s.fut, DT)
    groups = {"all": np.ones(len(s), bool), **{c: cls == i for i, c in enumerate(CLASSES)}}
    slow = motion_now(s.hist, DT)["speed"] < MOVING_MPS
    turning = cls == CLASSES.index("turning")
    if (turning & slow).any():
        groups["turning, moving now"] = turning & ~slow
        groups[f"turning, < {MOVING_MPS:g} m/s now"] = turning & slow
    return groups, cls


def flagged(hist, groups: dict) -> dict:
    """How many windows of each group domain_flags marks (c2ftp_runtime/domain.py), per flag."""
    f = domain_flags(hist, DT)
    return {g: {"n": int(sel.sum()), **{k: int((v & sel).sum()) for k, v in f.items()}}
            for g, sel in groups.items() if sel.any()}


def flag_line(fl: dict) -> str:
    return ("out of the training domain (c2ftp_runtime.domain.domain_flags): " + "; ".join(
        f"{g} {v['any']} of {v['n']} (yaw rate {v['yaw_rate']}, speed {v['speed']}, heading vs motion "
        f"{v['heading_vs_motion']}, sideways {v.get('sideways', 0)})" for g, v in fl.items()
        if g in ("all", "straight", "turning", "standing")))


def table(title: str, res: dict, groups) -> list[str]:
    models = list(res)
    rows = [f"**{title}** (minADE / minFDE at 5 s in m, miss rate = minFDE at 5 s > 2 m)", "",
            "| windows | n | " + " | ".join(models) + " |", "|---|---|" + "---|" * len(models)]
    for g in groups:
        first = res["c2ftp"].get(g)
        if first is None:
            continue
        cells = []
        for m in models:
            r = res[m][g]
            cells.append(f"{r['minADE'][-1]:.2f} / {r['minFDE'][-1]:.2f}, MR {r['miss_rate_2m']:.2f}")
        rows.append(f"| {g} | {first['n']} | " + " | ".join(cells) + " |")
    return rows + [""]


def plot(path: Path, cases: list) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, axes = plt.subplots(2, (len(cases) + 1) // 2, figsize=(4.2 * ((len(cases) + 1) // 2), 8.4))
    for ax, (title, hist, fut, smp, ctra) in zip(axes.ravel(), cases):
        for k in range(ctra.shape[0]):
            ax.plot(ctra[k, :, 0], ctra[k, :, 1], color="tab:orange", lw=0.6, alpha=0.6,
                    label="CTRA grid (the issue's, fixed)" if k == 0 else None)
        for k in range(smp.shape[0]):
            ax.plot(smp[k, :, 0], smp[k, :, 1], color="tab:blue", lw=0.7, alpha=0.6,
                    label="C2F-TP samples" if k == 0 else None)
        ax.plot(hist[:, 0], hist[:, 1], "k.-", lw=1.5, ms=3, label="history")
        ax.plot(fut[:, 0], fut[:, 1], "g.-", lw=1.8, ms=3, label="truth")
        ax.set_title(title, fontsize=9)
        ax.set_aspect("equal", adjustable="datalim")
        ax.grid(alpha=0.3)
        ax.set_xlabel("x (m, right)")
        ax.set_ylabel("y (m, forward)")
    for ax in axes.ravel()[len(cases):]:
        ax.axis("off")
    axes.ravel()[0].legend(fontsize=7, loc="best")
    fig.suptitle("turning cases, target frame (the bundle's samples at its default tau, K 20, seed 0)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--max-samples", type=int, default=None, help="a seeded subset (rng 0) of each test split")
    ap.add_argument("--splits", default=",".join(SPLITS), help=f"comma-separated, of {list(SPLITS)}")
    ap.add_argument("--no-synthetic", action="store_true", help="leave out the synthetic scenes")
    ap.add_argument("--seeds", default="0,1,2")
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--out", default=str(ROOT / "benchmarks/results/turning"))
    ap.add_argument("--bundle", default=str(BUNDLE), help="the bundle scored as c2ftp (default: the shipped one)")
    ap.add_argument("--baseline", default=None, help="another bundle scored beside it (c2ftp_baseline)")
    ap.add_argument("--lane-paths", default=None, metavar="DIR", help="the CommonRoad scenes of the MONA split "
                    "(e.g. ../shared/data/mona/east): its windows scored once more with their lane paths "
                    "(c2ftp.evaluation.scene_lanes), as c2ftp_lanes")
    ap.add_argument("--bent", action="store_true", help="also each test split bent (every sample laid onto a "
                    "bent road: c2ftp.evaluation.turn_mix.bent_copy), scored with the first seed only")
    a = ap.parse_args(argv)
    seeds = [int(x) for x in a.seeds.split(",")]
    splits = [x for x in a.splits.split(",") if x]
    if not splits or any(x not in SPLITS for x in splits):
        ap.error(f"--splits {a.splits!r}; expected a comma-separated subset of {list(SPLITS)}")
    out = Path(a.out)
    bundles = {"c2ftp": Path(a.bundle), **({"c2ftp_baseline": Path(a.baseline)} if a.baseline else {})}
    from c2ftp_runtime import load_manifest
    taus = {k: load_manifest(b).diffusion.default_steps for k, b in bundles.items()}
    def shown(b):  # a path inside the checkout is reported relative to it
        return None if b is None else (str(Path(b).resolve().relative_to(ROOT)) if Path(b).resolve().is_relative_to(ROOT) else b)
    rep = {"bundle": shown(a.bundle), "baseline": shown(a.baseline), "tau": taus, "k": 20, "sampling_seeds": seeds,
           "motion_classes": DEFINITION, "grids_tuned_on": "each split's val.npz (synthetic: MONA's)",
           "splits": {}}
    md = ["# Turning benchmark (benchmarks/turning.py)", "",
          f"Bundle {rep['bundle']} (c2ftp; baseline: {rep['baseline']}) through the runtime Predictor, its default tau "
          f"({taus}), K 20, mean over sampling seeds {seeds}; "
          "CV = the last step's velocity kept; cv_grid / ctra_grid = 20 samples each, tuned on the split's val.", ""]
    specs, cases = {}, []
    for name in splits:
        d = SPLITS[name]
        t0 = time.time()
        test = SampleSet.load(DATA_ROOT / d / "test.npz")
        full_n = len(test)
        test = subset(test, a.max_samples)
        val = SampleSet.load(DATA_ROOT / d / "val.npz")
        sp = specs[name] = tuned_specs(val)
        groups, cls = class_groups(test)
        paths = lane_info = None
        if a.lane_paths and name == "mona":
            paths, lane_info = window_lane_paths(test, [a.lane_paths])
        res, keep = score(test, groups, sp, seeds, a.threads, bundles, lane_paths=paths)
        rep["splits"][name] = {"test": f"{d}/test.npz", "windows": len(test), "of": full_n,
                               "subset": None if len(test) == full_n else f"seeded (rng 0) {len(test)} of {full_n}",
                               "counts": class_counts(cls), "specs": {m: g.to_dict() for m, g in sp.items()},
                               "domain_flags": flagged(test.hist, groups), "models": res,
                               "lane_paths": None if lane_info is None else {"scenes": shown(a.lane_paths), **lane_info},
                               "seconds": time.time() - t0}
        md += table(f"{name} test ({len(test)}{'' if len(test) == full_n else f' of {full_n}, seeded subset'} windows)",
                    res, groups)
        md += [flag_line(rep["splits"][name]["domain_flags"]), ""]
        if lane_info is not None:
            md += [f"c2ftp_lanes: c2ftp with each window's lane paths from its scene ({shown(a.lane_paths)}; "
                   f"c2ftp.evaluation.scene_lanes): {lane_info['with_paths']} of {lane_info['windows']} windows in a "
                   f"lanelet, {lane_info['frame_mismatch']} frames not matching; the runtime's rule "
                   "(c2ftp_runtime/lane_paths.py) fires where a moving target's lanes curve", ""]
        if name == "mona":
            turn = np.flatnonzero(cls == 1)
            for i in turn[np.linspace(0, turn.size - 1, 3).astype(int)] if turn.size else []:
                cases.append((f"MONA test #{i} (turning)", test.hist[i], test.fut[i], keep["c2ftp"][i],
                              keep["ctra_issue"][i]))
                if "c2ftp_lanes" in keep:
                    cases.append((f"MONA test #{i}, with lane paths", test.hist[i], test.fut[i],
                                  keep["c2ftp_lanes"][i], keep["ctra_issue"][i]))
        print(f"{name}: {len(test)} windows in {time.time() - t0:.0f} s", flush=True)
        if a.bent:
            bent = bent_copy(test)
            bgroups, bcls = class_groups(bent)
            bres, _ = score(bent, bgroups, sp, seeds[:1], a.threads, bundles)
            rep["splits"][f"{name} bent"] = {"windows": len(bent), "counts": class_counts(bcls), "models": bres,
                                             "sampling_seeds": seeds[:1], "bend": "turn_mix.bent_copy (seed 7)"}
            md += table(f"{name} test bent ({len(bent)} windows, seed {seeds[0]})", bres, bgroups)
    if not a.no_synthetic:
        syn, meta = turning_set()
        groups, cls = class_groups(syn)
        groups.update({f"kind={k}": meta["kind"] == k for k in ("circle", "turn90", "uturn", "straight", "standing")})
        for off in sorted(set(meta["offset_s"][meta["kind"] == "turn90"])):
            groups[f"turn90+uturn, turn starts {off:+g} s"] = (np.isin(meta["kind"], ("turn90", "uturn"))
                                                               & (meta["offset_s"] == off))
        if "mona" not in specs:
            specs["mona"] = tuned_specs(SampleSet.load(DATA_ROOT / SPLITS["mona"] / "val.npz"))
        res, keep = score(syn, groups, specs["mona"], seeds, a.threads, bundles)
        rep["synthetic"] = {"module": "c2ftp/data/turning.py", "windows": len(syn), "counts": class_counts(cls),
                            "grids": "MONA val's", "domain_flags": flagged(syn.hist, groups), "models": res}
        md += table(f"synthetic scenes ({len(syn)} windows, c2ftp/data/turning.py)", res, groups)
        md += [flag_line(rep["synthetic"]["domain_flags"]), ""]
        for kind, off in (("turn90", 1.0), ("uturn", 0.0), ("circle", 0.0)):
            i = int(np.flatnonzero((meta["kind"] == kind) & (meta["offset_s"] == off))[0])
            cases.append((f"synthetic {syn.recording[i].removeprefix('synthetic/')}", syn.hist[i], syn.fut[i],
                          keep["c2ftp"][i], keep["ctra_issue"][i]))
    out.parent.mkdir(parents=True, exist_ok=True)
    atomic_write_json(out.with_suffix(".json"), rep)
    out.with_suffix(".md").write_text("\n".join(md))
    plot(out.with_suffix(".png"), cases)
    print("\n".join(md))
    print(f"wrote {out.with_suffix('.json')}, .md, .png")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
