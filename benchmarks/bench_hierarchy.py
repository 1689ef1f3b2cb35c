"""Benchmark suite 'hierarchy' (see benchmarks/README.md): python benchmarks/bench_hierarchy.py [--quick]."""

import sys

from softprio.cli import main

if __name__ == "__main__":
    sys.exit(main(["bench", "hierarchy", *sys.argv[1:]]))
