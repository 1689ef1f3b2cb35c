"""The Python API tells what the CLI's summary tells: a warning (and a count on the controller)
when a tick is relaxed or falls back, and when the first state violates a constraint."""

from __future__ import annotations

import numpy as np
import pytest

from softprio.errors import SoftprioWarning
from softprio.fast import compile_controller
from softprio.scenario import build_episode, load_scenario

FAST_BALL = "world.obstacles.ball.motion={type: linear, position: [0.575, -0.2, 0.425], velocity: [0.0, 3.0, 0.0]}"


@pytest.mark.parametrize("compiled", [False, True])
def test_relaxed_ticks_warn_once_and_are_counted(compiled: bool) -> None:
    ep = build_episode(load_scenario("paper-static", [FAST_BALL]))
    ctrl = compile_controller(ep.controller, ep.world.scene(0.0)) if compiled else ep.controller
    with pytest.warns(SoftprioWarning, match="needed slack") as record:
        for k in range(100):
            out = ctrl.tick(ep.plant.q.copy(), ep.plant.v.copy(), ep.sensor.measure(k * 0.01))
            ep.plant.step(out.command)
    assert sum("needed slack" in str(w.message) for w in record) == 1  # once, then counted
    assert ctrl.status_counts["relaxed"] >= 2 and sum(ctrl.status_counts.values()) == 100


@pytest.mark.parametrize("compiled", [False, True])
def test_start_inside_a_safety_distance_warns(compiled: bool) -> None:
    ep = build_episode(load_scenario("paper-static", ["world.obstacles.ball.motion.position=[0.6, 0.011, 0.567]"]))
    ctrl = compile_controller(ep.controller, ep.world.scene(0.0)) if compiled else ep.controller
    with pytest.warns(SoftprioWarning, match="clearance_tool0_ball"):
        ctrl.tick(ep.plant.q.copy(), np.zeros(6), ep.world.scene(0.0))
