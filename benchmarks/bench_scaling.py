"""Benchmark suite 'scaling' (see benchmarks/README.md): python benchmarks/bench_scaling.py [--quick] [--out DIR]."""

import sys

from softprio.cli import main

if __name__ == "__main__":
    sys.exit(main(["bench", "scaling", *sys.argv[1:]]))
