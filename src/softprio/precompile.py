"""Compile the control tick ahead of time (``softprio compile``): Numba builds each kernel the
first time it runs and caches the machine code on disk, so the first controller of a new
installation would otherwise wait for it (tens of seconds) in its first tick."""

from __future__ import annotations

import time
from collections.abc import Callable

from softprio.fast import cache

#: Built-in scenes that together run every compiled path: (scenario, what it exercises, extra needed).
SCENES = [
    ("paper-static-improved", "acceleration level, sliding columns", None),
    ("paper-dynamic-obstacle-improved", "velocity level", None),
    ("ur5-cell", "collision rows (coal, broad phase)", None),
    ("ur5-static-torque", "torque level on MuJoCo", "mujoco"),
]


def compile_all(report: Callable[[str], None] = print) -> float:
    """Build the compiled controller of every scene in :data:`SCENES` (building runs one tick,
    see :meth:`CompiledController._prime`) and tick it a few times; returns the wall time [s].
    A scene whose optional extra is missing is skipped, and said so."""
    start = time.perf_counter()
    done = []
    cache.set_compiling(True)
    try:
        _compile_scenes(done, report)
    finally:
        cache.set_compiling(False)
    elapsed = time.perf_counter() - start
    marker = cache.marker_path()
    if marker is not None:
        marker.touch()
    where = cache.cache_location()
    report(f"softprio: compiled the control tick ({'; '.join(done)}) in {elapsed:.1f} s; cache: {where}")
    return elapsed


def _compile_scenes(done: list[str], report: Callable[[str], None]) -> None:
    import importlib.util

    from softprio.fast import compile_controller
    from softprio.scenario import build_episode, load_scenario

    for name, what, extra in SCENES:
        if extra is not None and importlib.util.find_spec(extra) is None:
            report(f"softprio: skipped {name} ({what}): needs the {extra!r} package (pip install 'softprio[physics]')")
            continue
        ep = build_episode(load_scenario(name, ["control.duration=0.05"]))
        scene = ep.world.scene(0.0)
        fast = compile_controller(ep.controller, scene)
        for k in range(5):
            out = fast.tick(ep.plant.q.copy(), ep.plant.v.copy(), ep.world.scene(k * ep.controller.dt))
            ep.plant.step(out.command)
        done.append(what)
