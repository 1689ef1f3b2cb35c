"""Suite ``coldstart``: how long a new user waits. Each measurement is a new Python process; a
fresh installation is a fresh Numba cache (``NUMBA_CACHE_DIR`` pointed at an empty folder), which
is what a new virtual environment has."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import time

from softprio.bench.common import Table

#: A first controller in a new process: import, build and compile (ready), then 1000 ticks.
PROBE = """
import json, sys, time
t0 = time.perf_counter()
import numpy as np
from softprio.fast import compile_controller
from softprio.scenario import build_episode, load_scenario
t1 = time.perf_counter()
ep = build_episode(load_scenario(sys.argv[1], ["control.duration=10.0"]))
fast = compile_controller(ep.controller, ep.world.scene(0.0))
t2 = time.perf_counter()
ticks = []
for k in range(int(sys.argv[2])):
    q, v, scene = ep.plant.q.copy(), ep.plant.v.copy(), ep.world.scene(k * ep.controller.dt)
    a = time.perf_counter()
    out = fast.tick(q, v, scene)
    ticks.append(time.perf_counter() - a)
    ep.plant.step(out.command)
print(json.dumps({"import_s": t1 - t0, "ready_s": t2 - t1, "first_tick_us": ticks[0] * 1e6,
                  "max_tick_us": max(ticks) * 1e6, "median_tick_us": float(np.median(ticks)) * 1e6}))
"""

#: Target of the issue: no tick after the controller is ready takes more than this [µs].
READY_TICK_TARGET_US = 1000.0


def _run(args: list[str], cache: str | None) -> tuple[float, str]:
    env = dict(os.environ)
    if cache is not None:
        env["NUMBA_CACHE_DIR"] = cache
    start = time.perf_counter()
    proc = subprocess.run(args, env=env, capture_output=True, text=True, check=True)
    return time.perf_counter() - start, proc.stdout


def _source_tree() -> str | None:
    """The checkout this softprio runs from (an editable install), or None (installed from a wheel)."""
    from pathlib import Path

    import softprio

    root = Path(softprio.__file__).resolve().parents[2]
    return str(root) if (root / "pyproject.toml").is_file() and (root / "src" / "softprio").is_dir() else None


def _fresh_venv(table: Table, ticks: str) -> None:
    """A new virtual environment, as a new user makes one: ``pip install <checkout>[physics]``
    (what ``make demo`` installs; packages may come from pip's local cache), ``softprio compile``,
    then the first run. Each phase timed as its own process."""
    tree = _source_tree()
    if tree is None:
        table.notes.append("fresh venv: skipped (softprio is not installed from a checkout)")
        return
    with tempfile.TemporaryDirectory() as venv:
        py = os.path.join(venv, "bin", "python")
        create, _ = _run([sys.executable, "-m", "venv", venv], None)
        install, _ = _run([py, "-m", "pip", "install", "--quiet", f"{tree}[physics]"], None)
        compiled, _ = _run([py, "-m", "softprio", "compile"], None)
        wall, out = _run([py, "-c", PROBE, "paper-static-improved", ticks], None)
        r = json.loads(out.strip().splitlines()[-1])
        table.add("fresh venv: python -m venv", "", create, "", "", "", "", "")
        table.add("fresh venv: pip install .[physics]", "", install, "", "", "", "", "")
        table.add("fresh venv: softprio compile", "its four scenes", compiled, "", "", "", "", "")
        table.add("fresh venv: first run", "paper-static-improved", wall, r["import_s"], r["ready_s"],
                  r["first_tick_us"], r["max_tick_us"], r["median_tick_us"])  # fmt: skip
        table.notes.append(
            f"fresh venv: from nothing to a running controller {create + install + compiled + wall:.0f} s "
            f"(venv {create:.0f} s, pip install {install:.0f} s with pip's cache as this machine had it, "
            f"softprio compile {compiled:.0f} s, first run {wall:.1f} s)."
        )


def run(quick: bool) -> list[Table]:
    """Fresh cache: ``softprio compile`` alone, and a first run without it; warm cache: the
    same first run again (paper-static-improved and ur5-cell); then a new virtual environment
    from scratch (:func:`_fresh_venv`). ``quick`` skips the fresh compiles and the venv (minutes)
    and uses the installation's own cache as the warm one."""
    ticks = "100" if quick else "1000"
    table = Table(
        f"Cold start: a new process builds a compiled controller and ticks it {ticks} times",
        ["Numba cache", "scene", "wall s", "import s", "until ready s", "first tick µs", "max tick µs",
         "median tick µs"],
    )  # fmt: skip
    compile_cmd = [sys.executable, "-m", "softprio", "compile"]
    with tempfile.TemporaryDirectory() as warm, tempfile.TemporaryDirectory() as fresh:
        if not quick:
            wall, _ = _run(compile_cmd, warm)
            table.add("fresh: softprio compile", "its four scenes", wall, "", "", "", "", "")
            wall, out = _run([sys.executable, "-c", PROBE, "paper-static-improved", ticks], fresh)
            r = json.loads(out.strip().splitlines()[-1])
            table.add("fresh, no compile ahead", "paper-static-improved", wall, r["import_s"], r["ready_s"],
                      r["first_tick_us"], r["max_tick_us"], r["median_tick_us"])  # fmt: skip
        worst = 0.0
        for scene in ("paper-static-improved", "ur5-cell"):
            wall, out = _run([sys.executable, "-c", PROBE, scene, ticks], None if quick else warm)
            r = json.loads(out.strip().splitlines()[-1])
            worst = max(worst, r["max_tick_us"])
            label = "warm (this installation's)" if quick else "warm (after softprio compile)"
            table.add(label, scene, wall, r["import_s"], r["ready_s"], r["first_tick_us"],
                      r["max_tick_us"], r["median_tick_us"])  # fmt: skip
    if not quick:
        _fresh_venv(table, ticks)
    table.notes.append(
        f"After the controller is ready (built and primed), max tick {worst:.0f} µs against a target of "
        f"{READY_TICK_TARGET_US:.0f} µs: {'met' if worst <= READY_TICK_TARGET_US else 'NOT met'} (one run; a shared "
        "machine's preemptions show in the max)."
    )
    table.notes.append(
        "'fresh' = an empty NUMBA_CACHE_DIR, as in a new virtual environment; `make install` / `make demo` run "
        "`softprio compile` once after installing. 'until ready' = build the episode and compile_controller "
        "(which runs one throwaway tick)."
    )
    return [table]
