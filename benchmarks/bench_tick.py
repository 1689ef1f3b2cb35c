"""Benchmark suite 'tick' (see benchmarks/README.md): python benchmarks/bench_tick.py [--quick] [--out DIR]."""

import sys

from softprio.cli import main

if __name__ == "__main__":
    sys.exit(main(["bench", "tick", *sys.argv[1:]]))
