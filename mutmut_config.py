"""mutmut 2 hook (``make mutation``): each mutated file runs only the fast tests that
exercise it (torch-free for runtime/), so that a mutant costs seconds, not a suite."""
from __future__ import annotations

FAST = "python -m pytest -x -q -p no:cacheprovider --no-header"
RUNTIME = ["tests/test_runtime_core.py", "tests/test_scheduler.py", "tests/test_native.py",
           "tests/test_frames.py", "tests/test_placement_metrics.py", "tests/test_noise.py",
           "tests/test_boundaries.py"]
TESTS = {
    "runtime/featurize.py": ["tests/test_featurize.py", "tests/test_frames.py", "tests/test_native.py"],
    "runtime/frames.py": ["tests/test_frames.py", "tests/test_native.py", "tests/test_boundaries.py"],
    "runtime/scheduler.py": ["tests/test_scheduler.py", "tests/test_runtime_core.py", "tests/test_boundaries.py"],
    "runtime/philox.py": ["tests/test_native.py", "tests/test_runtime_core.py"],
    "runtime/sampling.py": ["tests/test_noise.py", "tests/test_native.py", "tests/test_placement_metrics.py",
                            "tests/test_runtime_core.py", "tests/test_boundaries.py"],
    "runtime/slots.py": ["tests/test_native.py", "tests/test_runtime_core.py", "tests/test_boundaries.py"],
    "runtime/manifest.py": ["tests/test_runtime_core.py", "tests/test_boundaries.py"],
    "runtime/plausibility.py": ["tests/test_runtime_core.py", "tests/test_frames.py"],
    "c2ftp/modules/slots.py": ["tests/test_sparse.py", "tests/test_boundaries.py"],
    "c2ftp/layers/attention.py": ["tests/test_sparse.py", "tests/test_boundaries.py"],
}


def pre_mutation(context):
    tests = TESTS.get(context.filename, RUNTIME)
    context.config.test_command = f"{FAST} {' '.join(tests)}"
