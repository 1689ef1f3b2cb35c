"""Benchmark suite 'table1' (see benchmarks/README.md): python benchmarks/bench_table1.py [--quick] [--out DIR]."""

import sys

from softprio.cli import main

if __name__ == "__main__":
    sys.exit(main(["bench", "table1", *sys.argv[1:]]))
