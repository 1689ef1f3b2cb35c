"""Benchmark suite 'solvers' (see benchmarks/README.md): python benchmarks/bench_solvers.py [--quick] [--out DIR]."""

import sys

from softprio.cli import main

if __name__ == "__main__":
    sys.exit(main(["bench", "solvers", *sys.argv[1:]]))
