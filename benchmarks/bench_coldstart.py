"""Benchmark suite 'coldstart' (benchmarks/README.md): python benchmarks/bench_coldstart.py [--quick] [--out DIR]."""

import sys

from softprio.cli import main

if __name__ == "__main__":
    sys.exit(main(["bench", "coldstart", *sys.argv[1:]]))
