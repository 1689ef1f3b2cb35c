"""Benchmark suite 'realtime' (see benchmarks/README.md): python benchmarks/bench_realtime.py [--quick] [--out DIR]."""

import sys

from softprio.cli import main

if __name__ == "__main__":
    sys.exit(main(["bench", "realtime", *sys.argv[1:]]))
