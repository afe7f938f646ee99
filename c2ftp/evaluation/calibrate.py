"""``c2ftp calibrate``: a bundle's sampling settings chosen on validation splits, written as a
new bundle with the same graphs (format 1.7): the step count, the refinement's weight per
future step (blend.py) and the kinematic samples for turning histories (turn_mix.py).

    c2ftp calibrate --bundle runtime/c2ftp_runtime/bundles/c2ftp-edge --steps 5 \\
        --val ngsim=data/metric/val.npz --val commonroad=data/commonroad/val.npz --val mona=data/mona/val.npz \\
        --test ngsim=data/metric/test.npz ... --out runs/calibrated --json runs/calibrated/calibration.json
"""
from __future__ import annotations

import dataclasses
from pathlib import Path

from c2ftp.data.samples import SampleSet
from c2ftp_runtime.manifest import FORMAT_VERSION, load_manifest, schedule_from

from . import blend, turn_mix


def predict_runs(bundle, s: SampleSet, steps: int, seeds, show: bool, plausibility: bool = True) -> list:
    from c2ftp.evaluation.cli import predict_bundle
    outs = [predict_bundle(bundle, s, steps=steps, k=None, seed=sd, show=show, threads=1, plausibility=plausibility)
            for sd in seeds]
    return [(o["refined"], o["samples"]) for o in outs]


def calibrate(bundle: Path, val: dict, steps: int, seeds=(0, 1, 2), test: dict | None = None,
              show: bool = True) -> dict:
    """``val`` / ``test`` {domain: SampleSet} -> the report (blend and turn-mix studies; the
    settings under "settings")."""
    dt_s = load_manifest(bundle).feature_spec.dt_s
    runs = {d: predict_runs(bundle, s, steps, seeds, show) for d, s in val.items()}
    tests = {d: (predict_runs(bundle, s, steps, seeds, show), s.fut) for d, s in (test or {}).items()}
    b = blend.study(runs, {d: s.fut for d, s in val.items()}, tests)
    w = b["refine_blend"]
    sets = {}
    for d, s in val.items():
        sets[d] = (s, blend.blend(*runs[d][0], w), False)
        bent = turn_mix.bent_copy(s)
        sets[f"{d} bent"] = (bent, blend.blend(*predict_runs(bundle, bent, steps, seeds[:1], show, False)[0], w), True)
    t = turn_mix.study(sets, dt_s)
    return {"schema": "c2ftp-calibration/1", "bundle": str(bundle), "steps": steps, "seeds": list(seeds),
            "blend": b, "turns": t, "settings": {"default_steps": steps, "refine_blend": w, "turns": t["chosen"]}}


def write_bundle(src: Path, out: Path, settings: dict, note: dict, metrics: dict | None = None) -> None:
    """``src``'s graphs and files with its manifest's sampling settings replaced (format 1.7),
    atomically; the graphs' hashes are checked on the way in. ``metrics``: the evaluations of
    the calibrated bundle to record (``src``'s are never carried over: they ran other settings)."""
    from c2ftp_runtime.turns import TurnMix
    m = load_manifest(src)
    d = m.diffusion
    steps = int(settings["default_steps"])
    schedules = dict(d.schedules)
    schedules.setdefault(steps, schedule_from(d.scheduler(), steps))
    diff = dataclasses.replace(d, default_steps=steps, schedules=dict(sorted(schedules.items())),
                               refine_blend=tuple(settings["refine_blend"]))
    turns = None if settings.get("turns") is None else TurnMix.from_json(settings["turns"])
    new = dataclasses.replace(m, format_version=FORMAT_VERSION, diffusion=diff, turns=turns,
                              provenance={**m.provenance, "calibration": note}, metrics=metrics or {})
    new.check()
    from c2ftp_export.rewrite import rewrite_manifest
    rewrite_manifest(src, out, new)  # reads back, hashes and schedules checked


def run_calibrate(a) -> None:
    from c2ftp.config import ConfigError
    from c2ftp.io import atomic_write_json as write_json
    if not a.settings_from and not (a.val and a.json):
        raise ConfigError("c2ftp calibrate: --val (one per domain) and --json are needed, or --settings-from REPORT")

    def named(items):
        out = {}
        for item in items or []:
            name, sep, path = item.partition("=")
            if not sep:
                name, path = Path(item).parent.name, item
            out[name] = SampleSet.load(path)
        return out
    if a.settings_from:  # a report written before: its settings, no study run again
        import json
        rep = json.loads(Path(a.settings_from).read_text())
    else:
        rep = calibrate(Path(a.bundle), named(a.val), a.steps, tuple(a.seeds), named(a.test), show=not a.quiet)
        write_json(Path(a.json), rep)
    print(blend.markdown(rep["blend"]))
    print(f"kinematic samples for turning histories: {rep['turns']['chosen']}")
    if a.out:
        from c2ftp_export.cli import _metrics
        note = {"steps": rep["steps"], "seeds": rep["seeds"], "val": sorted(rep["blend"]["n"]),
                "blend_ramp": rep["blend"]["chosen"]["ramp"], "report": Path(a.settings_from or a.json).name}
        write_bundle(Path(a.bundle), Path(a.out), rep["settings"], note, _metrics(a.metrics))
        print(f"wrote {a.out} (format {FORMAT_VERSION}, default tau {a.steps})")
