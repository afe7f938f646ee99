"""mutmut 2 hook (``make mutation``): each mutated file runs only the fast tests that
exercise it (torch-free for runtime/), so that a mutant costs seconds, not a suite."""
from __future__ import annotations

FAST = "python -m pytest -x -q -p no:cacheprovider --no-header"
RUNTIME = ["runtime/tests/test_runtime_core.py", "runtime/tests/test_scheduler.py", "tests/test_native.py",
           "tests/test_frames.py", "tests/test_placement_metrics.py", "tests/test_noise.py",
           "tests/test_boundaries.py"]
TESTS = {
    "runtime/c2ftp_runtime/featurize.py": ["tests/test_featurize.py", "tests/test_frames.py", "tests/test_native.py"],
    "runtime/c2ftp_runtime/frames.py": ["tests/test_frames.py", "tests/test_native.py", "tests/test_boundaries.py"],
    "runtime/c2ftp_runtime/scheduler.py": ["runtime/tests/test_scheduler.py", "runtime/tests/test_runtime_core.py", "tests/test_boundaries.py"],
    "runtime/c2ftp_runtime/philox.py": ["tests/test_native.py", "runtime/tests/test_runtime_core.py"],
    "runtime/c2ftp_runtime/sampling.py": ["tests/test_noise.py", "tests/test_native.py", "tests/test_placement_metrics.py",
                            "runtime/tests/test_runtime_core.py", "tests/test_boundaries.py"],
    "runtime/c2ftp_runtime/slots.py": ["tests/test_native.py", "runtime/tests/test_runtime_core.py", "tests/test_boundaries.py"],
    "runtime/c2ftp_runtime/manifest.py": ["runtime/tests/test_runtime_core.py", "tests/test_boundaries.py"],
    "runtime/c2ftp_runtime/plausibility.py": ["runtime/tests/test_runtime_core.py", "tests/test_frames.py"],
    "c2ftp/modules/slots.py": ["tests/test_sparse.py", "tests/test_boundaries.py"],
    "c2ftp/layers/attention.py": ["tests/test_sparse.py", "tests/test_boundaries.py"],
    "runtime/c2ftp_runtime/resample.py": ["runtime/tests/test_scene.py", "tests/test_runtime.py"],
    "runtime/c2ftp_runtime/scene.py": ["runtime/tests/test_scene.py"],
    "runtime/c2ftp_runtime/io.py": ["runtime/tests/test_scene.py", "tests/test_cli.py"],
    "runtime/c2ftp_runtime/cli.py": ["tests/test_cli_errors.py", "tests/test_cli.py", "tests/test_bench.py"],
    "runtime/c2ftp_runtime/inspect_bundle.py": ["tests/test_cli.py", "runtime/tests/test_versions.py"],
    "runtime/c2ftp_runtime/synthetic.py": ["runtime/tests/test_runtime_core.py", "tests/test_bites.py"],
    "runtime/c2ftp_runtime/_sources.py": ["runtime/tests/test_native_guard.py"],
    "runtime/c2ftp_runtime/errors.py": ["runtime/tests/test_runtime_core.py", "tests/test_cli_errors.py"],
    # c2ftp: data
    "c2ftp/data/augment.py": ["tests/test_augment.py"],
    "c2ftp/data/samples.py": ["tests/test_bites.py", "tests/test_featurize.py", "tests/test_readers.py"],
    "c2ftp/data/ngsim_metric.py": ["tests/test_bites.py", "tests/test_readers.py"],
    "c2ftp/data/ngsim.py": ["tests/test_readers.py"],
    "c2ftp/data/highd.py": ["tests/test_readers.py"],
    "c2ftp/data/commonroad.py": ["tests/test_readers.py", "tests/test_frames.py", "tests/test_training_recipe.py",
                                 "tests/test_replay.py"],
    "c2ftp/data/track_csv.py": ["tests/test_readers.py", "tests/test_frames.py"],
    "c2ftp/data/tracks.py": ["tests/test_readers.py"],
    "c2ftp/data/prepare.py": ["tests/test_readers.py", "tests/test_cli.py"],
    "c2ftp/data/batches.py": ["tests/test_augment.py", "tests/test_wta.py"],
    # c2ftp: metrics and losses
    "c2ftp/metrics/trajectory.py": ["tests/test_metrics.py", "tests/test_bites.py", "tests/test_placement_metrics.py", "tests/test_augment.py",
                                    "tests/test_wta.py"],
    "c2ftp/metrics/kinematic_grid.py": ["tests/test_baselines.py"],
    "c2ftp/losses/gaussian.py": ["tests/test_bites.py", "tests/test_training_recipe.py", "tests/test_model.py"],
    # c2ftp: training, evaluation
    "c2ftp/training/objectives.py": ["tests/test_bites.py", "tests/test_training_recipe.py", "tests/test_augment.py",
                                     "tests/test_wta.py", "tests/test_model.py"],
    "c2ftp/training/loop.py": ["tests/test_training_recipe.py", "tests/test_model.py"],
    "c2ftp/training/checkpoint.py": ["tests/test_model.py", "tests/test_wta.py"],
    "c2ftp/training/cli.py": ["tests/test_model.py", "tests/test_wta.py", "tests/test_cli_errors.py"],
    "c2ftp/evaluation/report.py": ["tests/test_training_recipe.py", "tests/test_wta.py", "tests/test_cli.py"],
    "c2ftp/evaluation/cli.py": ["tests/test_cli.py", "tests/test_wta.py", "tests/test_cli_errors.py"],
    # export
    "export/parity.py": ["tests/test_bites.py", "tests/test_noise.py", "tests/test_runtime.py"],
    "export/bundle.py": ["tests/test_runtime.py", "tests/test_noise.py", "tests/test_placement_metrics.py"],
    "export/cli.py": ["tests/test_bites.py", "tests/test_runtime.py", "tests/test_cli_errors.py"],
    "export/graphs.py": ["tests/test_runtime.py", "tests/test_sparse.py"],
    "export/model_card.py": ["tests/test_runtime.py"],
    # the CLI
    "c2ftp/cli.py": ["tests/test_cli.py", "tests/test_cli_errors.py", "tests/test_bench.py"],
    "c2ftp/config.py": ["tests/test_training_recipe.py", "tests/test_cli_errors.py", "tests/test_model.py"],
    "c2ftp/replay.py": ["tests/test_replay.py"],
}


def pre_mutation(context):
    tests = TESTS.get(context.filename, RUNTIME)
    context.config.test_command = f"{FAST} {' '.join(tests)}"
