"""``c2ftp-runtime``: the integrator's command line (numpy + onnxruntime only).

    c2ftp-runtime predict --input scene.csv --out pred.json    # tracks or prepared samples
    c2ftp-runtime inspect [BUNDLE]                            # what a bundle holds, is it sound
    c2ftp-runtime bench [--bundle DIR] [--targets 1,32,64]    # latency at scene scale, where it goes

Bad input ends with one line on stderr and exit status 2 (3: ``inspect`` found a broken bundle).
"""
from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

from .errors import C2FTPError, InputError


class OneLineParser(argparse.ArgumentParser):
    """argparse that reports a bad argument in one line (and exit 2), no usage dump."""

    def error(self, message):
        self.exit(2, f"{self.prog}: error: {message}\n")


def _int_at_least(text: str, low: int) -> int:
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not an integer; expected >= {low}") from None
    if v < low:
        raise argparse.ArgumentTypeError(f"{v}; expected an integer >= {low}")
    return v


def positive_int(text: str) -> int:  # argparse types naming the bad value
    return _int_at_least(text, 1)


def nonneg_int(text: str) -> int:
    return _int_at_least(text, 0)


def positive_float(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number; expected > 0") from None
    if not v > 0 or v == float("inf"):
        raise argparse.ArgumentTypeError(f"{v}; expected a finite number > 0")
    return v


def _bundle(arg) -> Path:
    from . import default_bundle
    return Path(arg) if arg else default_bundle()


def _providers(arg):
    return arg.split(",") if arg else None


def load_samples(path: Path) -> tuple:
    """(hist, nbrs, nbrs_mask) of a prepared .npz; InputError naming the file when it is not one."""
    try:
        with np.load(path, allow_pickle=False) as z:
            missing = [k for k in ("hist", "nbrs", "nbrs_mask") if k not in z.files]
            if missing:
                raise InputError(f"{path}: missing arrays {missing}; expected hist, nbrs, nbrs_mask")
            return z["hist"], z["nbrs"], z["nbrs_mask"]
    except (OSError, ValueError) as e:
        if isinstance(e, C2FTPError):
            raise
        raise InputError(f"{path}: not a readable .npz ({e})") from None


def predict_file(a, lane_paths=None) -> None:
    """``predict``: a prepared .npz (hist, nbrs, nbrs_mask) or a track CSV -> predictions.
    ``lane_paths``: predict_tracks' (a dict, or a function of the targets' ids, origins and
    directions, e.g. a LaneMap's for_targets); track input only."""
    from .io import read_tracks_csv, write_prediction
    from .predictor import Predictor
    fmt = a.format or {".json": "json", ".csv": "csv"}.get(Path(a.out).suffix, "npz")
    path = Path(a.input)
    if not path.is_file():
        raise InputError(f"{path}: input not found; expected a .npz of prepared samples or a track .csv")
    if path.suffix not in (".npz", ".csv"):
        raise InputError(f"{path}: suffix {path.suffix!r}; expected .npz (prepared samples) "
                         "or .csv (tracks: vehicle_id,t_s,x_m,y_m[,lane][,heading_rad])")
    p = Predictor(_bundle(a.bundle), steps=a.steps, k=a.k, seed=a.seed, threads=a.threads,
                  plausibility=not a.no_plausibility, providers=_providers(a.providers))
    extra = {}
    if path.suffix == ".npz":
        if lane_paths is not None:
            raise InputError(f"{path}: prepared samples with lane paths from a map; expected a track .csv in the "
                             "map's frame (the map is looked up at each track's position)")
        out = p.predict(*load_samples(path))
    else:
        t = read_tracks_csv(path)
        tp = p.predict_tracks(t.vehicle_id, t.t_s, t.x_m, t.y_m, t.lane, heading_rad=t.heading_rad,
                              lane_paths=lane_paths)
        out = tp.prediction
        extra = {"vehicle_id": tp.vehicle_ids, "origin_xy": tp.origin_xy, "forward_xy": tp.forward_xy,
                 "trajectories_xy": tp.trajectories_xy}
    write_prediction(Path(a.out), fmt, out, extra, p.spec.dt_s)
    print(f"wrote {a.out} ({fmt}): trajectories {list(out.trajectories.shape)} (m, target frame), "
          f"tau {p.steps}, K {p.k}", file=sys.stderr)


def inspect_cmd(a) -> int:
    from .inspect_bundle import format_inspection, inspect_bundle
    r = inspect_bundle(_bundle(a.bundle))
    print(json.dumps(r, indent=1) if a.json else format_inspection(r))
    return 0 if r["ok"] else 3


def int_list(text: str) -> list[int]:
    """argparse type: comma-separated integers >= 0, e.g. 1,32,64."""
    try:
        vals = [int(v) for v in text.split(",")]
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r}; expected comma-separated integers such as 1,32,64") from None
    if min(vals) < 0:
        raise argparse.ArgumentTypeError(f"{text!r}; expected integers >= 0")
    return vals


def positive_int_list(text: str) -> list[int]:
    vals = int_list(text)
    if min(vals) < 1:
        raise argparse.ArgumentTypeError(f"{text!r}; expected integers >= 1")
    return vals


SPLIT = ("coarse", "context", "estimator", "numpy")


def split_of(timing: dict) -> dict:
    """A call's ms by part (Prediction.timing): each graph's ms over the parts run at once /
    parts (its share of the wall time when the parts are balanced; exact at one thread), and
    numpy = the rest of the wall time (slot packing, sampling, reverse updates, glue; at threads
    > 1 also the time a part waits for a core or for the other part)."""
    parts = timing.get("parts", 1.0) or 1.0
    out = {k: timing[f"{k}_cpu_ms"] / parts for k in SPLIT[:3]}
    out["numpy"] = max(0.0, timing["wall_ms"] - sum(out.values()))
    return out


def bench(bundle, targets, taus, calls: int, threads=1, inputs=None, providers=None) -> list[dict]:
    """Latency of whole predictions (ms per call, p50 / p90) at each number of targets, tau and
    threads (an int or a list), and where the time goes (``split_ms``: medians of split_of).
    ``inputs``: (hist, nbrs, nbrs_mask) to take the targets from (default: synthetic scenes)."""
    from .predictor import Predictor
    from .synthetic import scene_inputs
    if inputs is None:
        inputs = scene_inputs(max(targets), seed=0)
    n = inputs[0].shape[0]
    if max(targets) > n:
        raise InputError(f"targets up to {max(targets)}; the inputs hold {n}")
    thread_list = [threads] if isinstance(threads, int) else list(threads)
    rows = []
    for tau in taus:
        for th in thread_list:
            p = Predictor(bundle, steps=tau, threads=th, providers=providers)
            for b in targets:
                h, nb, m = (x[:b] for x in inputs)
                for _ in range(3):
                    p.predict(h, nb, m)
                ts, splits = [], []
                for _ in range(calls):
                    t0 = time.perf_counter()
                    out = p.predict(h, nb, m)
                    ts.append((time.perf_counter() - t0) * 1e3)
                    if getattr(out, "timing", None):
                        splits.append(split_of(out.timing))
                p50, p90 = (float(v) for v in np.percentile(ts, [50, 90]))
                row = {"tau": tau, "targets": b, "threads": th, "calls": calls, "p50_ms": p50,
                       "p90_ms": p90, "per_target_ms": p50 / b}
                if splits:
                    row["split_ms"] = {k: float(np.median([s[k] for s in splits])) for k in SPLIT}
                rows.append(row)
    return rows


def bench_cmd(a) -> None:
    from .io import atomic_write_json
    from .manifest import load_manifest
    bundle = _bundle(a.bundle)
    taus = a.taus or sorted(load_manifest(bundle).diffusion.schedules)
    targets = a.targets
    inputs = None
    if a.inputs:
        inputs = load_samples(Path(a.inputs))
    rows = bench(bundle, targets, taus, a.calls, a.threads, inputs, _providers(a.providers))
    from . import backend
    print(f"bundle {bundle}; threads {','.join(map(str, a.threads))}; core {backend()}; "
          f"{'inputs ' + a.inputs if a.inputs else 'synthetic scenes'}; median of {a.calls} calls")
    print("| tau | threads | targets | p50 ms | p90 ms | per target ms | coarse | context | estimator | numpy |\n"
          "|---|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        sp = r.get("split_ms")
        cols = " | ".join(f"{sp[k]:.2f}" for k in SPLIT) if sp else " | ".join("-" for _ in SPLIT)
        print(f"| {r['tau']} | {r['threads']} | {r['targets']} | {r['p50_ms']:.2f} | {r['p90_ms']:.2f} | "
              f"{r['per_target_ms']:.3f} | {cols} |")
    if a.json:
        atomic_write_json(Path(a.json), {"bundle": str(bundle), "backend": backend(), "rows": rows})


def add_predict_args(s) -> None:
    s.add_argument("--bundle", default=None, help="bundle directory (default: the one that ships with the runtime)")
    s.add_argument("--input", required=True, help="prepared samples (.npz: hist, nbrs, nbrs_mask) or tracks (.csv)")
    s.add_argument("--out", required=True, help="output file (.npz, .json or .csv)")
    s.add_argument("--steps", type=positive_int, default=None, help="tau, reverse steps (default: the bundle's)")
    s.add_argument("--k", type=positive_int, default=None, help="samples per target (default: the bundle's)")
    s.add_argument("--seed", type=nonneg_int, default=0, help="noise seed (the same seed, the same samples)")
    s.add_argument("--threads", type=positive_int, default=None,
                   help="cores for one call (default: the usable cores, at most 2)")
    s.add_argument("--format", default=None, choices=["npz", "json", "csv"],
                   help="output format (default: from the --out suffix, else npz)")
    s.add_argument("--providers", default=None,
                   help="comma-separated onnxruntime execution providers (default CPUExecutionProvider)")
    s.add_argument("--no-plausibility", action="store_true", help="skip the unit / frame sanity checks")


def build_parser() -> argparse.ArgumentParser:
    p = OneLineParser(prog="c2ftp-runtime", description="C2F-TP trajectory prediction over an ONNX bundle "
                      "(numpy + onnxruntime).")
    sub = p.add_subparsers(dest="command", metavar="COMMAND", parser_class=OneLineParser)
    s = sub.add_parser("predict", help="predict from prepared samples (.npz) or raw tracks (.csv)")
    add_predict_args(s)
    s.set_defaults(func=predict_file)
    s = sub.add_parser("inspect", help="what a bundle holds and whether it loads; exit 3 when broken")
    s.add_argument("bundle", nargs="?", default=None, help="bundle directory (default: the shipped one)")
    s.add_argument("--json", action="store_true", help="the report as JSON instead of text")
    s.set_defaults(func=inspect_cmd)
    s = sub.add_parser("bench", help="latency of whole predictions at 1-64 targets and each tau")
    s.add_argument("--bundle", default=None, help="bundle directory (default: the shipped one)")
    s.add_argument("--targets", type=positive_int_list, default=[1, 32, 64], help="targets per call (comma-separated)")
    s.add_argument("--taus", type=positive_int_list, default=None,
                   help="reverse steps, comma-separated (default: the bundle's tabulated ones)")
    s.add_argument("--calls", type=positive_int, default=50, help="timed calls per configuration")
    s.add_argument("--threads", type=positive_int_list, default=[1, 2],
                   help="cores for one call, comma-separated (default 1,2)")
    s.add_argument("--inputs", default=None, help="prepared .npz to draw the targets from (default: synthetic)")
    s.add_argument("--providers", default=None, help="comma-separated onnxruntime execution providers")
    s.add_argument("--json", default=None, help="write the rows here")
    s.set_defaults(func=bench_cmd)
    return p


def run(argv, parser: argparse.ArgumentParser) -> int:
    """Parse and run; every refusal (C2FTPError, a missing file) becomes one line and exit 2."""
    a = parser.parse_args(argv)
    if not getattr(a, "func", None):
        parser.print_help()
        return 0
    try:
        rc = a.func(a)
    except (C2FTPError, OSError) as e:
        print(f"{parser.prog} {a.command}: error: {e}", file=sys.stderr)
        return 2
    return int(rc or 0)


def main(argv=None) -> int:
    return run(argv, build_parser())


if __name__ == "__main__":
    sys.exit(main())
