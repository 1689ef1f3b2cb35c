"""Benchmark suite 'robot' (see benchmarks/README.md): python benchmarks/bench_robot.py [--quick] [--out DIR]."""

import sys

from softprio.cli import main

if __name__ == "__main__":
    sys.exit(main(["bench", "robot", *sys.argv[1:]]))
