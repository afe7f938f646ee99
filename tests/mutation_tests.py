"""The tests each mutated file runs against in `make mutation` (tests/run_mutation.sh): the
fast tests that exercise it. mutmut 3 runs, of these, only the tests that execute the mutated
function; the whole suite would cost minutes per mutant of a function every stage uses (the
scheduler's: 118 tests, 121 s on this VM)."""
from __future__ import annotations

# a file not listed below: the runtime's own suite
DEFAULT = ["runtime/tests/test_runtime_core.py", "runtime/tests/test_scheduler.py", "runtime/tests/test_versions.py",
           "runtime/tests/test_scene.py", "tests/test_native.py", "tests/test_frames.py", "tests/test_placement_metrics.py",
           "tests/test_noise.py", "tests/test_boundaries.py", "tests/test_runtime.py"]
MODEL = ["tests/test_model_parts.py", "tests/test_model.py", "tests/test_sparse.py", "tests/test_wta.py", "tests/test_objectives.py", "tests/test_checkpoint.py",
         "-k", "not real_data and not torchrun and not same_seed"]
TESTS = {
    "runtime/c2ftp_runtime/predictor.py": DEFAULT + ["runtime/tests/test_predictor_inputs.py"],
    "runtime/c2ftp_runtime/backends.py": DEFAULT + ["runtime/tests/test_native_guard.py"],
    "runtime/c2ftp_runtime/session.py": DEFAULT,
    "runtime/c2ftp_runtime/featurize.py": ["tests/test_featurize.py", "tests/test_frames.py", "tests/test_native.py"],
    "runtime/c2ftp_runtime/frames.py": ["tests/test_frames.py", "tests/test_native.py", "tests/test_boundaries.py"],
    "runtime/c2ftp_runtime/scheduler.py": ["runtime/tests/test_scheduler.py", "runtime/tests/test_runtime_core.py", "tests/test_boundaries.py"],
    "runtime/c2ftp_runtime/philox.py": ["tests/test_native.py", "runtime/tests/test_runtime_core.py"],
    "runtime/c2ftp_runtime/sampling.py": ["tests/test_noise.py", "tests/test_native.py", "tests/test_placement_metrics.py",
                            "runtime/tests/test_runtime_core.py", "tests/test_boundaries.py"],
    "runtime/c2ftp_runtime/sampling_numpy.py": ["tests/test_noise.py", "tests/test_native.py", "tests/test_placement_metrics.py",
                                  "runtime/tests/test_runtime_core.py", "tests/test_boundaries.py"],
    "runtime/c2ftp_runtime/slots.py": ["tests/test_native.py", "runtime/tests/test_runtime_core.py", "tests/test_boundaries.py"],
    "runtime/c2ftp_runtime/manifest.py": ["runtime/tests/test_manifest_schedules.py"] + DEFAULT + ["tests/test_cli.py"],
    "runtime/c2ftp_runtime/plausibility.py": DEFAULT + ["tests/test_readers.py", "runtime/tests/test_plausibility.py"],
    "c2ftp/modules/slots.py": ["tests/test_sparse.py", "tests/test_boundaries.py"],
    "c2ftp/layers/attention.py": ["tests/test_sparse.py", "tests/test_boundaries.py"],
    # the torch model: its fast tests (not the three that train on real data or run torchrun:
    # 40 s a mutant of every forward pass)
    **{f: MODEL for f in ("c2ftp/layers/conditioning.py", "c2ftp/layers/wave_mlp.py", "c2ftp/modules/coarse.py",
                          "c2ftp/modules/denoiser.py", "c2ftp/modules/vlstm.py", "c2ftp/modules/wta.py")},
    "runtime/c2ftp_runtime/resample.py": ["runtime/tests/test_resample.py", "runtime/tests/test_scene.py", "tests/test_runtime.py"],
    "runtime/c2ftp_runtime/scene.py": ["runtime/tests/test_scene_rules.py", "runtime/tests/test_scene.py"],
    "runtime/c2ftp_runtime/io.py": ["runtime/tests/test_io.py", "runtime/tests/test_scene.py", "tests/test_cli.py"],
    "runtime/c2ftp_runtime/cli.py": ["runtime/tests/test_runtime_cli.py", "tests/test_cli_errors.py", "tests/test_cli.py"],
    "runtime/c2ftp_runtime/inspect_bundle.py": ["runtime/tests/test_inspect_sources.py", "tests/test_cli.py", "runtime/tests/test_versions.py"],
    "runtime/c2ftp_runtime/synthetic.py": ["runtime/tests/test_inspect_sources.py", "runtime/tests/test_runtime_core.py", "tests/test_bites.py"],
    "runtime/c2ftp_runtime/_sources.py": ["runtime/tests/test_inspect_sources.py", "runtime/tests/test_native_guard.py"],
    "runtime/c2ftp_runtime/errors.py": ["runtime/tests/test_runtime_core.py", "tests/test_cli_errors.py"],
    # the kinematic and turning rules: their own tests (known circles, lines, jumps by construction)
    "runtime/c2ftp_runtime/domain.py": ["runtime/tests/test_domain.py", "runtime/tests/test_sideways.py",
                                        "runtime/tests/test_turns.py"],
    "runtime/c2ftp_runtime/kinematics.py": ["runtime/tests/test_kinematics.py", "tests/test_ctra_grid.py", "tests/test_kinematic_base.py",
                                            "runtime/tests/test_turns.py", "runtime/tests/test_sideways.py"],
    "runtime/c2ftp_runtime/turns.py": ["runtime/tests/test_turns.py", "runtime/tests/test_sideways.py"],
    "runtime/c2ftp_runtime/sideways.py": ["runtime/tests/test_sideways.py"],
    "c2ftp/data/interaction.py": ["tests/test_interaction.py"],
    "runtime/c2ftp_runtime/lane_paths.py": ["runtime/tests/test_lane_paths.py", "tests/test_scene_lanes.py"],
    # c2ftp: data
    "c2ftp/data/augment.py": ["tests/test_augment.py"],
    "c2ftp/data/samples.py": ["tests/test_samples_build.py", "tests/test_batches.py", "tests/test_bites.py", "tests/test_featurize.py", "tests/test_readers.py"],
    "c2ftp/data/ngsim_metric.py": ["tests/test_reader_fields.py", "tests/test_prepare.py", "tests/test_bites.py", "tests/test_readers.py"],
    "c2ftp/data/ngsim.py": ["tests/test_reader_fields.py", "tests/test_readers.py"],
    "c2ftp/data/highd.py": ["tests/test_reader_fields.py", "tests/test_readers.py"],
    "c2ftp/data/commonroad.py": ["tests/test_commonroad_reader.py", "tests/test_frames.py", "tests/test_replay.py",
                                 "tests/test_readers.py"],
    "c2ftp/data/track_csv.py": ["tests/test_track_csv.py", "tests/test_readers.py", "tests/test_frames.py"],
    "c2ftp/data/tracks.py": ["tests/test_tracks.py", "tests/test_reader_fields.py", "tests/test_readers.py"],
    "c2ftp/data/prepare.py": ["tests/test_prepare.py", "tests/test_readers.py", "tests/test_cli.py"],
    "c2ftp/data/batches.py": ["tests/test_batches.py", "tests/test_augment.py", "tests/test_wta.py"],
    # c2ftp: metrics and losses
    "c2ftp/metrics/trajectory.py": ["tests/test_metrics.py", "tests/test_bites.py", "tests/test_placement_metrics.py", "tests/test_augment.py",
                                    "tests/test_wta.py"],
    "c2ftp/metrics/kinematic_grid.py": ["tests/test_baselines.py"],
    "c2ftp/losses/gaussian.py": ["tests/test_bites.py", "tests/test_training_recipe.py", "tests/test_model.py"],
    # c2ftp: training, evaluation
    "c2ftp/training/objectives.py": ["tests/test_objectives.py", "tests/test_stages.py", "tests/test_bites.py", "tests/test_training_recipe.py", "tests/test_augment.py",
                                     "tests/test_wta.py", "tests/test_model.py"],
    "c2ftp/training/loop.py": ["tests/test_loop.py", "tests/test_loop_ranks.py", "tests/test_training_recipe.py"],
    "c2ftp/training/checkpoint.py": ["tests/test_checkpoint.py", "tests/test_stages.py", "tests/test_model.py", "tests/test_wta.py"],
    "c2ftp/training/cli.py": ["tests/test_stage_validation.py", "tests/test_stages.py", "tests/test_cli_errors.py",
                              "tests/test_recipes.py"],
    "c2ftp/training/recipes.py": ["tests/test_recipes.py"],
    "c2ftp/stage_settings.py": ["tests/test_stage_settings.py", "tests/test_config.py", "tests/test_training_recipe.py",
                                "tests/test_recipes.py"],
    "c2ftp/modules/coarse_to_fine.py": ["tests/test_coarse_to_fine.py", "tests/test_objectives.py", "tests/test_stage_validation.py"],
    "c2ftp/data/paths.py": ["tests/test_prepare.py", "tests/test_commonroad_reader.py"],
    "c2ftp/evaluation/report.py": ["tests/test_report.py", "tests/test_training_recipe.py", "tests/test_wta.py", "tests/test_cli.py"],
    "c2ftp/evaluation/cli.py": ["tests/test_evaluate_wiring.py", "tests/test_evaluation_cli.py", "tests/test_cli.py", "tests/test_cli_errors.py"],
    # export
    "export/parity.py": ["tests/test_bites.py", "tests/test_noise.py", "tests/test_runtime.py"],
    "export/bundle.py": ["tests/test_bundle_export.py", "tests/test_noise.py", "tests/test_placement_metrics.py"],
    "export/cli.py": ["tests/test_export_cli.py", "tests/test_bites.py", "tests/test_cli_errors.py"],
    "export/graphs.py": ["tests/test_runtime.py", "tests/test_sparse.py"],
    "export/model_card.py": ["tests/test_model_card.py", "tests/test_runtime.py"],
    # the CLI
    "c2ftp/cli.py": ["tests/test_cli_commands.py", "tests/test_cli_parser.py", "tests/test_cli.py", "tests/test_cli_errors.py", "tests/test_benchmark_parts.py",
                     "tests/test_readers.py"],
    "c2ftp/config.py": ["tests/test_config.py", "tests/test_training_recipe.py", "tests/test_cli_errors.py"],
    # not tests/test_replay.py (the embedded recording end to end, with its GIF): its pieces are test_replay_parts.py
    "c2ftp/replay.py": ["tests/test_replay_parts.py"],
    "c2ftp/evaluation/plots.py": ["tests/test_plots.py", "tests/test_cli.py", "tests/test_replay.py"],
    "c2ftp/bench_report.py": ["tests/test_bench_report.py"],
    # not tests/test_bench.py: 25 s a mutant, every function; its pieces are tests/test_benchmark_parts.py
    "c2ftp/benchmark.py": ["tests/test_benchmark_parts.py", "tests/test_cli_errors.py"],
    "c2ftp/demo.py": ["tests/test_demo.py", "tests/test_cli_errors.py"],
    "c2ftp/extras.py": ["tests/test_config.py", "tests/test_cli_errors.py"],
    "c2ftp/io.py": ["tests/test_cli.py"],
    "c2ftp/progress.py": ["tests/test_progress.py"],
}
