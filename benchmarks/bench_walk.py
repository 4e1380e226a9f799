"""Kernel throughput and worker scaling: the same as ``mcspot bench`` (see mcspot/bench.py).

    python benchmarks/bench_walk.py [--spots N] [--repeats K] [--realizations R] [--json]
"""
import sys

from mcspot.cli import main

if __name__ == "__main__":
    sys.exit(main(["bench", *sys.argv[1:]]))
