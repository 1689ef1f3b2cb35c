"""Benchmark suite 'campaign' (see benchmarks/README.md): python benchmarks/bench_campaign.py [--quick] [--out DIR]."""

import sys

from softprio.cli import main

if __name__ == "__main__":
    sys.exit(main(["bench", "campaign", *sys.argv[1:]]))
