"""Data-pipeline speed: all 370 metric CSVs (214k rows) -> samples, on one core.

    OMP_NUM_THREADS=1 python benchmarks/prepare_speed.py [../shared/data/ngsim/chenshimao_us101_partial]

Prints the median of 3 runs for reading and for building samples (target: < 60 s total).
"""
from __future__ import annotations

import statistics
import sys
import time
from pathlib import Path

from c2ftp.data.prepare import read_tracks
from c2ftp.data.samples import build_samples


def main():
    root = Path(__file__).resolve().parents[1]
    src = Path(sys.argv[1]) if len(sys.argv) > 1 else root.parent / "shared/data/ngsim/chenshimao_us101_partial"
    reads, builds = [], []
    for _ in range(3):
        t0 = time.perf_counter()
        tracks = read_tracks("ngsim-metric", [src], show_progress=False)
        t1 = time.perf_counter()
        s = build_samples(tracks)
        t2 = time.perf_counter()
        reads.append(t1 - t0)
        builds.append(t2 - t1)
    print(f"{len(tracks)} rows -> {len(s)} samples: read {statistics.median(reads):.2f} s, "
          f"build {statistics.median(builds):.2f} s, total {statistics.median(reads) + statistics.median(builds):.2f} s "
          "(median of 3; target < 60 s)")


if __name__ == "__main__":
    main()
