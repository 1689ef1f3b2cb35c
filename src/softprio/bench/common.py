"""Shared machinery of the benchmark suites: timing, statistics, tables, saved results.

Rules (see README "Performance"): medians and tail quantiles over many calls after a
warm-up; things compared are measured alternately in the same process, so a noisy
neighbour slows both; results are saved as JSON and Markdown next to the printed table.
"""

from __future__ import annotations

import os
import platform
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from softprio.fileio import atomic_write_text, strict_json


def machine() -> dict[str, str | int]:
    """What the numbers were measured on."""
    cpu = platform.processor() or "unknown"
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return {
        "cpu": cpu,
        "cores": os.cpu_count() or 0,
        "python": platform.python_version(),
        "system": f"{platform.system()} {platform.release()}",
        "numpy": np.__version__,
    }


def stats_us(samples_s: Sequence[float] | np.ndarray) -> dict[str, float]:
    """Median, p95, p99 (µs) and count of timings given in seconds."""
    x = np.asarray(samples_s, dtype=float) * 1e6
    if x.size == 0:
        return {"median_us": float("nan"), "p95_us": float("nan"), "p99_us": float("nan"), "n": 0}
    return {
        "median_us": float(np.median(x)),
        "p95_us": float(np.percentile(x, 95)),
        "p99_us": float(np.percentile(x, 99)),
        "n": int(x.size),
    }


def alternate(calls: dict[str, Callable[[int], object]], n: int, warmup: int = 50) -> dict[str, np.ndarray]:
    """Time each call(i) for i in range(n), the calls interleaved and their order rotated
    every iteration, after ``warmup`` untimed rounds. Returns seconds per call."""
    names = list(calls)
    for i in range(warmup):
        for name in names:
            calls[name](i % max(n, 1))
    out = {name: np.empty(n) for name in names}
    clock = time.perf_counter
    for i in range(n):
        order = names[i % len(names) :] + names[: i % len(names)]
        for name in order:
            fn = calls[name]
            t0 = clock()
            fn(i)
            out[name][i] = clock() - t0
    return out


@dataclass
class Table:
    """A result table: printed, and saved as Markdown and JSON."""

    title: str
    columns: list[str]
    rows: list[list[object]] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)

    def add(self, *row: object) -> None:
        """Append a row (one value per column)."""
        self.rows.append(list(row))

    def markdown(self) -> str:
        """The table as Markdown."""

        def fmt(x: object) -> str:
            if isinstance(x, float):
                return f"{x:.3g}" if abs(x) < 1e-2 or abs(x) >= 1e4 else f"{x:.2f}"
            return str(x)

        lines = [f"### {self.title}", "", "| " + " | ".join(self.columns) + " |"]
        lines.append("|" + "---|" * len(self.columns))
        lines += ["| " + " | ".join(fmt(x) for x in row) + " |" for row in self.rows]
        lines += [""] + [f"- {n}" for n in self.notes]
        return "\n".join(lines) + "\n"


def save(out: Path, suite: str, tables: list[Table], extra: dict | None = None) -> None:
    """Write ``out/<suite>.json`` and ``out/<suite>.md`` (atomically)."""
    payload = {
        "suite": suite,
        "machine": machine(),
        "when": time.strftime("%Y-%m-%d %H:%M:%S %Z"),
        "tables": [{"title": t.title, "columns": t.columns, "rows": t.rows, "notes": t.notes} for t in tables],
        **(extra or {}),
    }
    atomic_write_text(out / f"{suite}.json", strict_json(payload))
    header = f"## {suite}\n\nMachine: {payload['machine']['cpu']}, {payload['machine']['cores']} cores, "
    header += f"Python {payload['machine']['python']}; {payload['when']}\n\n"
    atomic_write_text(out / f"{suite}.md", header + "\n".join(t.markdown() for t in tables))
