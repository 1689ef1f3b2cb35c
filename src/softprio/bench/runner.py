"""``softprio bench [SUITE] [--quick] [--out DIR]``: run suites, print and save their tables."""

from __future__ import annotations

import importlib
from pathlib import Path

from softprio.bench.common import machine, save
from softprio.errors import SoftprioError

SUITES = ["tick", "scaling", "solvers", "peer", "table1", "realtime", "campaign", "coldstart", "robot", "hierarchy",
          "camera"]


def run_suites(names: list[str], quick: bool, out: Path) -> list[Path]:
    """Run the named suites (all when empty); returns the Markdown files written."""
    unknown = [n for n in names if n not in SUITES]
    if unknown:
        raise SoftprioError(f"unknown benchmark suite(s) {unknown}; choose from {SUITES}")
    written = []
    m = machine()
    print(f"machine: {m['cpu']}, {m['cores']} cores, Python {m['python']}")
    for name in names or SUITES:
        module = importlib.import_module(f"softprio.bench.{name}")
        tables = module.run(quick)
        for table in tables:
            print()
            print(table.markdown())
        save(out, name, tables, {"quick": quick})
        written.append(out / f"{name}.md")
    return written
