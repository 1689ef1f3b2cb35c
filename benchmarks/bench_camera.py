"""Benchmark suite 'camera' (see benchmarks/README.md): python benchmarks/bench_camera.py [--quick]."""

import sys

from softprio.cli import main

if __name__ == "__main__":
    sys.exit(main(["bench", "camera", *sys.argv[1:]]))
