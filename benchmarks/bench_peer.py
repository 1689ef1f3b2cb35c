"""Benchmark suite 'peer' (see benchmarks/README.md): python benchmarks/bench_peer.py [--quick] [--out DIR]."""

import sys

from softprio.cli import main

if __name__ == "__main__":
    sys.exit(main(["bench", "peer", *sys.argv[1:]]))
