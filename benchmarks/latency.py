"""Latency benchmark script: the same as `c2ftp bench`, kept here with the other benchmarks.

    python benchmarks/latency.py --json bench.json --plot bench.png [--quick] [--edge-only]
"""
import sys

from c2ftp.cli import main

if __name__ == "__main__":
    sys.exit(main(["bench", *sys.argv[1:]]))
