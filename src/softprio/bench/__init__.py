"""Benchmark suites (``softprio bench SUITE``): each prints tables and saves JSON + Markdown."""
