"""The ``c2ftp`` console script. Subcommands that need torch import it lazily."""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path


from c2ftp.extras import MissingExtra, need_torch  # noqa: F401  (MissingExtra: re-exported)
from c2ftp.training.recipes import RECIPES
from c2ftp_runtime.cli import (OneLineParser, add_predict_args, int_list, nonneg_int, positive_float, positive_int,
                               positive_int_list, run)

SOURCES = ("ngsim", "ngsim-metric", "commonroad", "highd", "interaction")  # c2ftp.data.prepare.READERS
SOURCE_HELP = ("which reader: ngsim (raw NGSIM), ngsim-metric (metric CSVs), commonroad (XML scenes), highd, "
               "interaction (vehicle_tracks_*.csv)")


def _prepare(a):
    from c2ftp.data.prepare import prepare
    s = prepare(a.source, a.paths, Path(a.out), split=a.split, show_progress=not a.quiet)
    print(json.dumps({k: v["samples"] for k, v in s["splits"].items()}))
    print(f"wrote {a.out} in {s['seconds']:.1f} s")


def _train(a):
    need_torch("train")
    from c2ftp.training.cli import run_train
    run_train(a)


def _evaluate(a):
    from c2ftp.evaluation.cli import run_evaluate
    run_evaluate(a)


def _calibrate(a):
    need_torch("calibrate")
    from c2ftp.evaluation.calibrate import run_calibrate
    run_calibrate(a)


def _export(a):
    need_torch("export")
    from c2ftp_export.cli import run_export
    run_export(a)


def _predict(a):
    from c2ftp_runtime.cli import predict_file
    lanes = None
    if a.lanelet2:
        from c2ftp.data.lanelet2 import lanelet2_map
        lanes = lanelet2_map(a.lanelet2).for_targets  # looked up at each target's own frame
    predict_file(a, lane_paths=lanes)


def _inspect(a):
    from c2ftp_runtime.cli import inspect_cmd
    return inspect_cmd(a)


def _replay(a):
    from c2ftp.data.prepare import read_tracks
    from c2ftp.replay import replay
    from c2ftp_runtime import Predictor, default_bundle
    from c2ftp_runtime.io import atomic_write_json
    p = Predictor(a.bundle or default_bundle(), steps=a.steps, threads=a.threads, seed=a.seed)
    road = None
    if a.source == "commonroad" and a.video:
        from c2ftp.data.commonroad import lane_bounds
        road = lambda rec: lane_bounds(a.paths, rec)  # noqa: E731  (the map of the replayed scene)
    lanes = None
    if a.lane_paths:
        if a.source != "commonroad":
            raise SystemExit(f"--lane-paths reads the scene's lanelets: expected --source commonroad, got {a.source}")
        from c2ftp.data.commonroad import lane_map
        lanes = lambda rec: lane_map(a.paths, rec)  # noqa: E731
    rep = replay(read_tracks(a.source, a.paths, show_progress=not a.quiet), p, recording=a.recording,
                 rate_hz=a.rate_hz, jitter_ms=a.jitter_ms, dropout=a.dropout, cadence_hz=a.cadence_hz,
                 duration_s=a.duration_s or None, seed=a.seed, video=a.video, show=not a.quiet, road=road,
                 budget_ms=a.budget_ms, ego_id=a.ego_id, lanes=lanes)
    print(json.dumps({k: rep[k] for k in ("recording", "ticks", "tick_ms", "tick_ms_by_objects", "tick_ms_by_size",
                                          "objects_per_tick", "rss_mb", "status_counts", "accuracy_5s", "budget",
                                          "lane_paths") if k in rep}, indent=1))
    if a.json:
        atomic_write_json(Path(a.json), rep)


def _demo(a):
    from c2ftp.demo import run_demo
    run_demo(a)




def _bench(a):
    need_torch("bench")
    from c2ftp.benchmark import run_bench_cli
    run_bench_cli(a)


STAGES = ("coarse", "denoiser", "joint", "refine", "vlstm", "wta")  # c2ftp.training.cli.STAGES
# what a recipe declares for each of its stages (c2ftp train --recipe takes none of them)
RECIPE_DECLARES = (("data", "--data"), ("init", "--init"), ("epochs", "--epochs"), ("batch_size", "--batch-size"),
                   ("max_train_samples", "--max-train-samples"), ("repeat", "--repeat"), ("model_set", "--model-set"),
                   ("train_set", "--train-set"))


def check_train_args(a, error) -> None:
    """``c2ftp train`` takes a STAGE with --data, or --recipe NAME [--stage STAGE]; ``error``
    (the subcommand's) names what is missing or does not go with a recipe."""
    if a.recipe is None:
        if a.recipe_stage:
            error(f"--stage {a.recipe_stage} goes with --recipe NAME; without a recipe the stage comes first: "
                  f"c2ftp train {a.recipe_stage} --data ...")
        if a.stage is None:
            error(f"the following arguments are required: stage (one of {', '.join(STAGES)}) or --recipe NAME")
        if not a.data:
            error("the following arguments are required: --data (or --recipe NAME)")
        return
    if a.stage:
        error(f"--recipe {a.recipe} with a stage {a.stage!r}; expected --stage {a.stage} for one stage of the recipe")
    given = [flag for dest, flag in RECIPE_DECLARES if getattr(a, dest) is not None]
    if a.preset != RECIPES[a.recipe].preset.name:
        given.append(f"--preset {a.preset}")
    if given:
        error(f"--recipe {a.recipe} declares each stage's data and settings (c2ftp/training/recipes.py); "
              f"expected none of {', '.join(given)}")


class _Parser(OneLineParser):
    """The top-level parser: a subcommand's arguments that argparse cannot relate checked after it."""
    train_parser = None

    def parse_known_args(self, args=None, namespace=None):
        a, rest = super().parse_known_args(args, namespace)
        if getattr(a, "command", None) == "train":
            check_train_args(a, self.train_parser.error)
        return a, rest


def build_parser() -> argparse.ArgumentParser:
    p = _Parser(prog="c2ftp", description="C2F-TP Edge: coarse-to-fine diffusion trajectory "
                      "prediction: data, training, evaluation, export (the runtime: c2ftp-runtime).")
    sub = p.add_subparsers(dest="command", metavar="COMMAND", parser_class=OneLineParser)

    s = sub.add_parser("prepare", help="recordings -> train/val/test sample sets (.npz)")
    s.add_argument("--source", required=True, choices=SOURCES, help=SOURCE_HELP)
    s.add_argument("paths", nargs="+", help="files or directories of the source")
    s.add_argument("--out", required=True, help="output directory")
    s.add_argument("--split", default="by-vehicle", choices=["by-vehicle", "all"],
                   help="by-vehicle: train / val / test 70 / 10 / 20 %% per recording (by recording for commonroad); "
                        "all: every sample in one split 'all'")
    s.add_argument("--quiet", action="store_true", help="no progress bars")
    s.set_defaults(func=_prepare)

    s = sub.add_parser("train", help="train a stage (needs the train extra)")
    s.add_argument("stage", nargs="?", choices=STAGES,
                   help="which stage (docs/DESIGN.md: denoiser, coarse, joint, refine; vlstm and wta are baselines); "
                        "or --recipe")
    s.add_argument("--recipe", choices=sorted(RECIPES),
                   help="train a declared recipe's stages in order (c2ftp/training/recipes.py: edge, the shipped "
                        "model; us101-only, its ablation) into --out; their data and settings are the recipe's")
    s.add_argument("--stage", dest="recipe_stage", metavar="STAGE", choices=STAGES,
                   help="with --recipe: only this stage of it")
    s.add_argument("--data", nargs="+", help="prepared directories (train.npz, val.npz); required with a STAGE")
    s.add_argument("--preset", default="edge", choices=["edge", "reference"], help="model sizes and recipe (default edge)")
    s.add_argument("--out", required=True, help="run directory")
    s.add_argument("--init", help="for joint / refine: run directory with coarse.pt (joint.pt) and denoiser.pt; for coarse: a warm start from its coarse.pt (same sizes; e.g. a new kinematic_base)")
    s.add_argument("--epochs", type=positive_int, help="override the preset's epoch count")
    s.add_argument("--batch-size", type=positive_int, help="targets per optimiser step (default: the preset's)")
    s.add_argument("--max-train-samples", type=nonneg_int, help="training samples per epoch (a new random subset each epoch; 0: the whole split; default: the preset's)")
    s.add_argument("--repeat", action="append", metavar="DIR=N",
                   help="repeat the train samples of one --data directory N times (raises its share of every "
                        "epoch, and of the lateral class frequencies and the denoiser's scale; validation "
                        "unchanged; recorded in the checkpoint; repeatable, once per directory)")
    s.add_argument("--seed", type=nonneg_int, default=0, help="torch's seed, the epochs' sample order and the validation subset")
    s.add_argument("--resume", action="store_true", help="continue from RUN_DIR/<stage>.last.pt (the same --data, --repeat, settings and --seed as that run)")
    s.add_argument("--device", default=None, help="cpu or cuda (default: cuda when present)")
    s.add_argument("--quiet", action="store_true", help="no progress bars")
    s.add_argument("--model-set", action="append", metavar="KEY=VALUE",
                   help="override a model size of the preset, e.g. eps_mlp_dims=256,512,256 (repeatable; "
                        "saved in the checkpoint)")
    s.add_argument("--train-set", action="append", metavar="KEY=VALUE",
                   help="override a training setting of the preset, e.g. joint_coarse_weight=0.3 (repeatable; "
                        "saved in the checkpoint)")
    s.set_defaults(func=_train)
    p.train_parser = s

    s = sub.add_parser("evaluate", help="metrics on a test split (checkpoint or bundle)")
    g = s.add_mutually_exclusive_group(required=True)
    g.add_argument("--checkpoint", help="run directory with coarse.pt, denoiser.pt, vlstm.pt")
    g.add_argument("--bundle", help="ONNX bundle directory (runtime, no torch)")
    s.add_argument("--data", nargs="+", help="prepared .npz file(s)")
    s.add_argument("--source", choices=SOURCES, help=SOURCE_HELP + "; with raw files instead of --data")
    s.add_argument("paths", nargs="*", help="raw files for --source")
    s.add_argument("--steps", type=positive_int, default=None, help="tau (default: the bundle's, with --checkpoint 10)")
    s.add_argument("--k", type=positive_int, default=None, help="samples per target (default: the bundle's, with --checkpoint 20)")
    s.add_argument("--seed", type=nonneg_int, default=0, help="sampling seed (without --seeds)")
    s.add_argument("--json", help="write the metrics JSON here")
    s.add_argument("--plot", help="write a PNG of a few test cases here")
    s.add_argument("--vlstm", help="vlstm.pt for the learned baseline (bundle mode; needs torch)")
    s.add_argument("--wta", default=None,
                   help="wta.pt of the winner-takes-all MLP peer (c2ftp train wta), or a comma-separated list of "
                        "several training seeds' checkpoints: model wta_mlp (their mean) and wta_mlp_seedN (needs torch)")
    s.add_argument("--placement", default=None, choices=["top_mode", "by_probability"],
                   help="which modes the K samples come from (default: the bundle's; with --checkpoint: by_probability)")
    s.add_argument("--noise", default=None, choices=["independent", "latin_hypercube"],
                   help="how the K samples' noise is drawn (default: the bundle's; with --checkpoint: latin_hypercube)")
    s.add_argument("--threads", type=positive_int, default=None, help="onnxruntime threads (bundle mode; default: all)")
    s.add_argument("--split", default="test", choices=["test", "all", "train", "val"],
                   help="with --source: which split of the files' samples (default test)")
    s.add_argument("--no-plausibility", action="store_true", help="skip the unit / frame sanity checks")
    s.add_argument("--lane-paths", default=None, metavar="DIR",
                   help="CommonRoad scenes the samples were cut from (e.g. ../shared/data/mona/east): each sample "
                        "gets its lane paths from its scene's lanelets (c2ftp.evaluation.scene_lanes; bundle mode)")
    s.add_argument("--seeds", type=int_list, default=None,
                   help="comma-separated sampling seeds (e.g. 0,1,2): mean and spread over them")
    s.add_argument("--grid-val", default=None,
                   help="prepared validation split (.npz) to choose the kinematic-grid baseline's values on "
                        "(default: -1.5..+1.0 m/s^2 x +-0.5 m)")
    s.set_defaults(func=_evaluate)

    s = sub.add_parser("export", help="checkpoint -> ONNX bundle (needs the train extra)")
    s.add_argument("--checkpoint", required=True, help="run directory (joint.pt or coarse.pt, refine.pt or denoiser.pt)")
    s.add_argument("--out", required=True, help="bundle directory to write")
    s.add_argument("--check", action="store_true", help="torch vs onnxruntime parity report")
    s.add_argument("--metrics", help="evaluation JSON to record in the manifest")
    s.add_argument("--data", help="prepared .npz for the parity check (default: synthetic)")
    s.add_argument("--placement", default="top_mode", choices=["top_mode", "by_probability"],
                   help="which modes the K samples come from, recorded in the manifest (chosen on val)")
    s.add_argument("--noise", default="independent", choices=["independent", "latin_hypercube"],
                   help="how the K samples' noise is drawn, recorded in the manifest (chosen on val)")
    s.add_argument("--roads", default="highway",
                   help="the road types the model is meant for, recorded in the manifest and model card")
    s.set_defaults(func=_export)

    s = sub.add_parser("calibrate", help="a bundle's sampling settings (steps, the refinement's weight per step, "
                       "kinematic samples for turning histories) chosen on val splits -> a new bundle (needs the train extra)")
    s.add_argument("--bundle", required=True, help="the bundle to calibrate (its graphs are copied unchanged)")
    s.add_argument("--val", action="append", metavar="NAME=SPLIT.npz",
                   help="a validation split per domain (repeat): the weights are chosen across them")
    s.add_argument("--test", action="append", metavar="NAME=SPLIT.npz",
                   help="test splits scored with the chosen weights beside the plain loop (report only)")
    s.add_argument("--steps", type=positive_int, default=5, help="reverse steps (tau) of the calibrated bundle")
    s.add_argument("--seeds", type=int_list, default=[0, 1, 2], help="sampling seeds the ratios are averaged over")
    s.add_argument("--json", help="write the calibration report here (required unless --settings-from)")
    s.add_argument("--out", help="write the calibrated bundle here (format 1.7)")
    s.add_argument("--settings-from", help="a calibration report written before: write --out with its settings "
                   "(no study run; e.g. again with --metrics once the bundle is evaluated)")
    s.add_argument("--metrics", help="evaluation JSONs of the calibrated bundle to record in its manifest "
                   "(NAME=FILE,...; as c2ftp export --metrics)")
    s.add_argument("--quiet", action="store_true", help="no progress bars")
    s.set_defaults(func=_calibrate)

    s = sub.add_parser("predict", help="predict from a prepared .npz or a raw track CSV (c2ftp-runtime predict)")
    add_predict_args(s)
    s.add_argument("--lanelet2", default=None, metavar="MAP",
                   help="a Lanelet2 map with metric nodes (.osm / INTERACTION's .osm_xy) in the tracks' frame: "
                        "samples along each vehicle's lanes where they curve (lane_paths)")
    s.set_defaults(func=_predict)

    s = sub.add_parser("bench", help="latency at scene scale: runtime vs torch eager (and a baseline "
                       "bundle), tau 3/10/15, 1-64 targets (needs the train extra)")
    s.add_argument("--bundle", default=None, help="edge bundle (default: the shipped one)")
    s.add_argument("--checkpoint", default=None, help="its run directory, for torch eager (default: shipped)")
    s.add_argument("--json", required=True, help="write the timings JSON here")
    s.add_argument("--plot", default=None, help="PNG of latency against tau")
    s.add_argument("--quick", action="store_true", help="a few calls per configuration (for tests)")
    s.add_argument("--calls", type=positive_int, default=100, help="timed calls per configuration")
    s.add_argument("--max-seconds", type=positive_float, default=120.0,
                   help="cap per configuration: fewer calls (>= 10) when one call is slow")
    s.add_argument("--edge-only", action="store_true", help="skip the (untrained) reference preset")
    s.add_argument("--baseline", default=None,
                   help="another bundle timed beside it in the same run (e.g. runtime/tests/fixtures/c2ftp-edge-1.0); "
                        "its run/ subdirectory, when present, gives its FLOPs")
    s.add_argument("--batches", type=positive_int_list, default=None, help="comma-separated targets per call (default 1,8,32,64)")
    s.add_argument("--inputs", default=None,
                   help="prepared split to draw the targets from (e.g. data/metric/test.npz; "
                        "default: the embedded NGSIM sample)")
    s.add_argument("--markdown", default=None, help="write the table to this file too")
    s.add_argument("--providers", default=None,
                   help="comma-separated onnxruntime execution providers for the runtime (default CPU)")
    s.add_argument("--block", type=positive_int, default=None,
                   help="interleave runtime / torch / baseline in turns of this many calls (default 10; 1: call by call)")
    s.set_defaults(func=_bench)

    s = sub.add_parser("inspect", help="what a bundle holds (version, graphs, shapes, tau, metrics) and "
                       "whether it is sound; exit 3 when broken")
    s.add_argument("bundle", nargs="?", default=None, help="bundle directory (default: the shipped one)")
    s.add_argument("--json", action="store_true", help="the report as JSON")
    s.set_defaults(func=_inspect)

    s = sub.add_parser("replay", help="a real recording played to a ScenePredictor at a tracker's rate, jitter "
                       "and dropouts: tick latency, memory, accuracy, optional GIF")
    s.add_argument("--source", required=True, choices=SOURCES, help=SOURCE_HELP)
    s.add_argument("paths", nargs="+", help="files or directories of the source")
    s.add_argument("--recording", default=None, help="which recording (default: the one with the most rows)")
    s.add_argument("--bundle", default=None, help="bundle directory (default: the shipped one)")
    s.add_argument("--steps", type=positive_int, default=None, help="tau (default: the bundle's)")
    s.add_argument("--threads", type=positive_int, default=1, help="onnxruntime threads (default 1)")
    s.add_argument("--rate-hz", type=positive_float, default=10.0, help="object lists per second")
    s.add_argument("--jitter-ms", type=float, default=0.0, help="uniform jitter of each list's time (+-ms)")
    s.add_argument("--dropout", type=float, default=0.0, help="probability an object misses a list")
    s.add_argument("--cadence-hz", type=positive_float, default=10.0, help="predictions per second")
    s.add_argument("--duration-s", type=positive_float, default=60.0, help="seconds of the recording to play")
    s.add_argument("--seed", type=nonneg_int, default=0, help="the jitter's, the dropouts' and the sampling's seed")
    s.add_argument("--json", default=None, help="write the report here")
    s.add_argument("--video", default=None, help="write a GIF of the scene with the predictions here")
    s.add_argument("--budget-ms", type=positive_float, default=None,
                   help="per-tick budget: objects beyond the ego's neighbours get fewer reverse steps (runtime budget.py)")
    s.add_argument("--ego-id", type=int, default=None, help="the vehicle whose position is the ego's (with --budget-ms)")
    s.add_argument("--lane-paths", action="store_true",
                   help="give each object its lane paths from the scene's lanelets (commonroad; runtime lane_paths.py)")
    s.add_argument("--quiet", action="store_true", help="no progress bar")
    s.set_defaults(func=_replay)

    s = sub.add_parser("demo", help="the shipped bundle on the shipped NGSIM sample")
    s.add_argument("--bundle", default=None, help="bundle directory (default: the shipped one)")
    s.add_argument("--out", default="demo_out", help="directory for the PNG and JSON")
    s.add_argument("--repeats", type=positive_int, default=20, help="latency calls per tau")
    s.set_defaults(func=_demo)
    return p


def main(argv=None) -> int:
    """Every refusal (C2FTPError: bad data, config, input, bundle; a missing file) ends in one
    line on stderr and exit 2 (c2ftp_runtime.cli.run)."""
    return run(argv, build_parser())


if __name__ == "__main__":
    sys.exit(main())
