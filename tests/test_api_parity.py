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


def test_fast_controller_compiles_or_says_why_and_follows_live_parameter_changes() -> None:
    from softprio.fast import CompiledController, fast_controller

    ep = build_episode(load_scenario("paper-static-improved"))
    ref_ep = build_episode(load_scenario("paper-static-improved"))
    fast = fast_controller(ep.controller, ep.world.scene(0.0))
    assert isinstance(fast, CompiledController)
    ref = ref_ep.controller
    ref.bind(ref_ep.world.scene(0.0))
    for k in range(300):
        # Change gains, a posture reference, an objective weight, a safety distance and the
        # smoothing on both; the compiled tick notices by itself (no refresh call).
        if k == 100:
            for c in (ep.controller, ref):
                c.tasks[0].kp, c.tasks[0].kd = 40.0, 12.0
                c.tasks[2].reference = c.tasks[2].reference + 0.1
                c.objectives[1].weight = 0.2
        if k == 200:
            for c in (ep.controller, ref):
                c.constraints[0].safety_distance = 0.12
                c.tuner.smoothing = 5.0
        q, v, scene = ref_ep.plant.q.copy(), ref_ep.plant.v.copy(), ref_ep.world.scene(k * 0.01)
        a, b = ref.tick(q, v, scene), fast.tick(q, v, scene)
        np.testing.assert_allclose(b.command, a.command, atol=1e-9 * (1 + np.abs(a.command).max()))
        ref_ep.plant.step(a.command)
    assert fast.refreshes == 2  # once per change, not per tick
    assert ref.constraints[0].bound == -0.12
    # Something without a compiled form: the reference controller, with a warning saying why.
    slow = build_episode(load_scenario("paper-static", ["tuner.solver=quadprog"]))
    with pytest.warns(SoftprioWarning, match="quadprog"):
        assert fast_controller(slow.controller, slow.world.scene(0.0)) is slow.controller


def test_live_parameters_reject_bad_values_and_in_place_edits() -> None:
    ep = build_episode(load_scenario("paper-static-improved"))
    ctrl = ep.controller
    with pytest.raises(ValueError, match="kp must be finite and ≥ 0"):
        ctrl.tasks[0].kp = float("nan")
    with pytest.raises(ValueError, match="weight must be finite and ≥ 0"):
        ctrl.objectives[0].weight = -1.0
    with pytest.raises(ValueError, match="gain must be finite and > 0"):
        ctrl.constraints[0].gain = 0.0
    with pytest.raises(ValueError, match="safety_distance must be finite and > 0"):
        ctrl.constraints[0].safety_distance = -0.1
    posture = next(t for t in ctrl.tasks if hasattr(t, "reference"))
    with pytest.raises(ValueError, match="read-only"):  # would bypass the change counter
        posture.reference[0] = 0.0
    caller = np.zeros_like(posture.reference)
    posture.reference = caller
    caller[0] = 1.0  # the task keeps its own copy
    assert posture.reference[0] == 0.0
    assert ctrl.constraints[0].safety_distance == pytest.approx(0.1)


def test_a_parameter_change_refreshes_only_the_controllers_that_read_it() -> None:
    """Live parameters are watched per controller: changing one controller's gain re-encodes
    that controller once, and leaves another compiled controller as it was."""
    one, two = (build_episode(load_scenario("paper-static-improved")) for _ in range(2))
    fast_one = compile_controller(one.controller, one.world.scene(0.0))
    fast_two = compile_controller(two.controller, two.world.scene(0.0))
    one.controller.tasks[0].kp = 40.0
    for k in range(3):
        fast_one.tick(one.plant.q.copy(), one.plant.v.copy(), one.world.scene(k * 0.01))
        fast_two.tick(two.plant.q.copy(), two.plant.v.copy(), two.world.scene(k * 0.01))
    assert (fast_one.refreshes, fast_two.refreshes) == (1, 0)
    assert fast_one.task_i.shape[0] == len(one.controller.tasks)


def test_an_inflation_change_is_applied_in_place_and_the_paths_still_agree() -> None:
    """A constraint's inflation (what the real-time loop's stale scene and the camera's blind
    policy change while the arm moves) reaches the compiled tick without a re-encoding, and the
    compiled and reference commands agree tick by tick as it grows, jumps back and changes with
    another parameter."""
    from softprio.fast import fast_controller

    ep = build_episode(load_scenario("paper-static-improved"))
    ref_ep = build_episode(load_scenario("paper-static-improved"))
    fast = fast_controller(ep.controller, ep.world.scene(0.0))
    ref = ref_ep.controller
    ref.bind(ref_ep.world.scene(0.0))
    for k in range(250):
        inflation = 0.002 * (k % 60) if k < 200 else 0.0
        for c in (ep.controller, ref):
            c.constraints[0].inflation = inflation
            if k == 120:
                c.tasks[0].kp = 30.0  # a change that does need the re-encoding, among the in-place ones
        q, v, scene = ref_ep.plant.q.copy(), ref_ep.plant.v.copy(), ref_ep.world.scene(k * 0.01)
        a, b = ref.tick(q, v, scene), fast.tick(q, v, scene)
        np.testing.assert_allclose(b.command, a.command, atol=1e-9 * (1 + np.abs(a.command).max()))
        np.testing.assert_allclose(b.alpha, a.alpha, atol=1e-9)
        ref_ep.plant.step(a.command)
    assert fast.refreshes == 1
    assert np.abs(np.asarray(ref_ep.plant.q) - np.asarray(ep.plant.q)).max() > 0.1  # the arm did move
