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
}


def pre_mutation(context):
    tests = TESTS.get(context.filename, RUNTIME)
    context.config.test_command = f"{FAST} {' '.join(tests)}"
