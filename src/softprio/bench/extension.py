"""The ``extension`` table of suite ``tick``: a user's own task and objective in the compiled tick
(examples/own_task.py: FramePositionTask and TargetDistance written as user code) against the
built-ins they copy, alternating tick by tick on the same states."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np

from softprio.bench.common import Table, alternate, stats_us

#: Target: a user's task and function cost at most this many times the built-ins of the same size.
TARGET_RATIO = 1.5
EXAMPLE = Path(__file__).resolve().parents[3] / "examples" / "own_task.py"


def extension_table(quick: bool) -> Table:
    table = Table(
        "Your own task and objective, compiled (UR5: reach + posture tasks, one distance objective)",
        ["written as", "median µs", "p95 µs", "p99 µs", "ticks", "/ built-ins"],
    )
    if not EXAMPLE.is_file():
        table.notes.append(f"skipped: {EXAMPLE} is not there (softprio is not run from its source tree)")
        return table
    from softprio import Robot, sim
    from softprio.scene import Scene

    spec = importlib.util.spec_from_file_location("own_task", EXAMPLE)
    example = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(example)
    q0 = np.array([-2.8, -2.0, -1.15, 0.0, 0.0, 0.0])
    mine, builtin = (example.controller(Robot.from_name("ur5"), q0, own) for own in (True, False))
    plant = sim.KinematicPlant(q0, np.zeros(6), 0.01, "acceleration")
    states = []
    for k in range(200 if quick else 1000):
        t = 0.01 * k
        goal = np.array([0.55, -0.35, 0.2]) + 0.08 * np.array([np.cos(0.6 * t), np.sin(0.6 * t), 0.0])
        scene = Scene(targets={"goal": (goal, 0.048 * np.array([-np.sin(0.6 * t), np.cos(0.6 * t), 0.0]))})
        states.append((plant.q.copy(), plant.v.copy(), scene))
        plant.step(builtin.tick(plant.q, plant.v, scene).command)
    mine.tick(*states[0])
    times = alternate({"user": lambda i: mine.tick(*states[i]), "built-in": lambda i: builtin.tick(*states[i])},
                      len(states))  # fmt: skip
    user, base = stats_us(times["user"]), stats_us(times["built-in"])
    ratio = user["median_us"] / base["median_us"]
    table.add("built-ins (FramePositionTask, TargetDistance)", base["median_us"], base["p95_us"], base["p99_us"],
              base["n"], 1.0)  # fmt: skip
    table.add("user code (PointTask, PointDistance)", user["median_us"], user["p95_us"], user["p99_us"], user["n"],
              ratio)  # fmt: skip
    table.notes.append(
        f"Both on the compiled tick ({mine.implementation}, {builtin.implementation}); target: user / built-ins ≤ "
        f"{TARGET_RATIO} ({'met' if ratio <= TARGET_RATIO else 'NOT met'} in this run)."
    )
    return table
