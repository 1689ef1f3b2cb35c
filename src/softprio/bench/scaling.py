"""Suite ``scaling``: tick time against the number of weights and against the robot."""

from __future__ import annotations

import numpy as np

from softprio.bench.common import Table, alternate, stats_us
from softprio.bench.problems import closed_loop_states, make_controller, start_configuration
from softprio.fast import compile_controller

SIZES = [2, 4, 6, 8, 10, 20, 50]
ROBOT_TASKS = {"ur5": 10, "panda": 10, "talos-upper": 20}


def _time(robot: str, n_tasks: int, states: int) -> dict[str, float]:
    ctrl, scene, _ = make_controller(robot, n_tasks)
    fast = compile_controller(ctrl, scene)
    xs, relaxed = closed_loop_states(fast, scene, start_configuration(ctrl), states)
    times = alternate({"t": lambda i: fast.tick(xs[i][0], xs[i][1], scene)}, states)["t"]
    return {**stats_us(times), "nv": ctrl.robot.nv, "rows": fast.A.shape[0], "relaxed": relaxed}


def run(quick: bool) -> list[Table]:
    """Compiled tick median/p99 for each size (UR5) and each robot."""
    states = 100 if quick else 1000
    by_size = Table(
        "Compiled tick vs number of weights n_t (UR5), on closed-loop states",
        ["n_t", "QP rows", "median µs", "p99 µs", "relaxed ticks"],
    )
    medians = []
    for n in SIZES:
        st = _time("ur5", n, states)
        by_size.add(n, st["rows"], st["median_us"], st["p99_us"], f"{st['relaxed']:.0%}")
        medians.append(st["median_us"])
    slope, intercept = np.polyfit(np.log(SIZES), np.log(medians), 1)
    by_size.notes.append(f"Fit median ≈ {np.exp(intercept):.1f} µs · n_t^{slope:.2f} over n_t = {SIZES}.")
    by_size.notes.append(
        f"Target 50 weights ≤ 2000 µs: measured {medians[-1]:.0f} µs — {'met' if medians[-1] <= 2000 else 'NOT met'}."
    )
    by_robot = Table(
        "Compiled tick vs robot, on closed-loop states",
        ["robot", "nv", "n_t", "QP rows", "median µs", "p99 µs", "relaxed ticks"],
    )
    for robot, n in ROBOT_TASKS.items():
        st = _time(robot, n, states)
        by_robot.add(robot, st["nv"], n, st["rows"], st["median_us"], st["p99_us"], f"{st['relaxed']:.0%}")
        if robot == "talos-upper":
            by_robot.notes.append(
                f"Target Talos upper body (fixed base) with 20 tasks ≤ 1000 µs: measured {st['median_us']:.0f} µs — "
                + ("met" if st["median_us"] <= 1000 else "NOT met")
            )
    return [by_size, by_robot]
