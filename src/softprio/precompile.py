"""Compile the control tick ahead of time (``softprio compile``): Numba builds each kernel the
first time it runs and caches the machine code on disk, so the first controller of a new
installation would otherwise wait for it (tens of seconds) in its first tick.

Numba compiles on one core; with two or more, a helper process compiles the tasks' and
functions' compiled rows in the reverse of the order the kernel asks for them, so that the
two meet halfway (both write the same on-disk cache; a function both compile is written twice,
identically)."""

from __future__ import annotations

import os
import subprocess
import sys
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
    helper = None
    if (os.cpu_count() or 1) > 1:
        helper = subprocess.Popen([sys.executable, "-m", "softprio.precompile", "--leaves"], stdout=subprocess.DEVNULL,
                                  stderr=subprocess.PIPE, text=True)  # fmt: skip
    try:
        _compile_scenes(done, report)
    finally:
        cache.set_compiling(False)
        if helper is not None:
            _, err = helper.communicate()
            if helper.returncode != 0:  # nothing lost: the scenes above compiled whatever it did not
                report(f"softprio: the helper compile process failed ({err.strip().splitlines()[-1:]})")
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


def compile_leaves() -> None:
    """Compile the built-in tasks' ``rows`` and functions' ``value`` (signature:
    :mod:`softprio.encoding`) on arrays of the kernel's own types, last first, then the
    infeasible ticks' QP builders (:mod:`softprio.tuners.relaxation`). The hierarchy columns'
    adapter is left to its first use (about 11 s once, then cached): on two cores it would put
    this helper on the critical path of every installation's compile."""
    import numpy as np

    from softprio.objectives import axis_alignment as fa
    from softprio.objectives import clearance, gaze_alignment, pose_distance, segment_clearance, target_distance
    from softprio.tasks import axis_alignment, damping, frame_position, gaze, orientation, pose, posture, repulsion

    nv, nf = 6, 2
    q, v, par, rhs, col = np.zeros(nv), np.zeros(nv), np.zeros(5 + 2 * nv + 9), np.zeros(6), np.zeros(nv)
    pos, rot, jac = np.zeros((nf, 3)), np.tile(np.eye(3), (nf, 1, 1)), np.zeros((nf, 6, nv))
    vel, drift, tgt, obs, jm = np.zeros((nf, 6)), np.zeros((nf, 6)), np.ones((1, 6)), np.ones((1, 6)), np.zeros((6, nv))
    ints = np.zeros(5, dtype=np.int64)
    for task in (pose, orientation, gaze, damping, repulsion, posture, axis_alignment, frame_position):
        task.rows(0, q, v, pos, rot, jac, vel, drift, tgt, obs, ints, par, jm, rhs, col)
    for fn in (pose_distance, gaze_alignment, segment_clearance, clearance, fa, target_distance):
        fn.value(q, v, pos, rot, jac, vel, tgt, obs, ints, par, np.zeros(nv))
    # Then what the kernel reaches last: the sliding columns and the limit rows.
    from softprio.fast import kernel, sliding

    U, columns = np.zeros((nv, 3)), np.zeros((2, 2))
    none = np.zeros((0, nv))  # no constraint: the columns stay zero
    sliding.sliding_columns(U, 2, np.zeros(1, dtype=np.int64), q.copy(), 0.01, none, columns[:, 0], np.zeros((0, 4)),
                            0.05, 0.0, q.copy(), np.zeros(1), q.copy(), 0.0, 0.0, np.zeros(3))  # fmt: skip
    kernel.limit_rows(0, 0.01, q, v, np.ones(4, dtype=np.int64), np.ones((4, nv)), U, np.zeros((3 * nv, 3)),
                       np.zeros((3 * nv, nv)), np.zeros(3 + 3 * nv), np.zeros(3 + 3 * nv), 0, 3)  # fmt: skip
    from softprio.tuners.relaxation import escape_problem, relaxed_problem, relaxed_problem_on_rows

    n, m = 3, 4
    H, f, A, rows = np.eye(n), np.zeros(n), np.zeros((m, n)), np.zeros(m)
    escape_problem(H, f, A, np.zeros((m, nv)), np.eye(nv), 1.0, 1.0, np.zeros(n), np.ones(n))
    relaxed_problem(H, f, A, rows, rows, np.ones(m), np.zeros(n), np.ones(n))
    relaxed_problem_on_rows(H, f, A, rows, rows, np.ones(m), np.zeros(n), np.ones(n), np.zeros(1, dtype=np.int64))


if __name__ == "__main__":
    if sys.argv[1:] == ["--leaves"]:
        compile_leaves()
