"""A user's own task and objective, written once as Numba functions (examples/own_task.py), run in
the compiled tick; one SoftPriorityController class that ticks compiled by default."""

from __future__ import annotations

import importlib.util
import warnings
from pathlib import Path

import numpy as np
import pytest

from softprio import Robot, SoftPriorityController, sim, tasks
from softprio import objectives as g
from softprio.errors import NotCompilableError, SoftprioWarning
from softprio.scene import Scene
from softprio.tuners import QPTuner

EXAMPLE = Path(__file__).parents[1] / "examples" / "own_task.py"
Q0 = np.array([-2.8, -2.0, -1.15, 0.0, 0.0, 0.0])


def _example():
    spec = importlib.util.spec_from_file_location("own_task", EXAMPLE)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _moving_goal(t: float) -> Scene:
    centre = np.array([0.55, -0.35, 0.2])
    goal = centre + 0.08 * np.array([np.cos(0.6 * t), np.sin(0.6 * t), 0.0])
    return Scene(targets={"goal": (goal, 0.048 * np.array([-np.sin(0.6 * t), np.cos(0.6 * t), 0.0]))})


def _run(ctrl, ticks: int = 150) -> list:
    plant = sim.KinematicPlant(Q0, np.zeros(6), 0.01, "acceleration")
    outs = []
    for k in range(ticks):
        out = ctrl.tick(plant.q, plant.v, _moving_goal(0.01 * k))
        outs.append((out.command.copy(), out.alpha.copy(), out.objective_values.copy()))
        plant.step(out.command)
    return outs


def test_user_task_and_objective_run_compiled_and_equal_the_builtins() -> None:
    ex = _example()
    mine = ex.controller(Robot.from_name("ur5"), Q0, True)
    builtin = ex.controller(Robot.from_name("ur5"), Q0, False)
    a, b = _run(mine), _run(builtin)
    assert mine.implementation == "compiled" and builtin.implementation == "compiled"
    for (ca, aa, oa), (cb, ab, ob) in zip(a, b, strict=True):
        np.testing.assert_allclose(ca, cb, rtol=0, atol=1e-10)
        np.testing.assert_allclose(aa, ab, rtol=0, atol=1e-10)
        np.testing.assert_allclose(oa, ob, rtol=0, atol=1e-12)


def test_user_classes_on_the_reference_path_equal_the_compiled_tick() -> None:
    """The reference path runs the user's same Numba functions from Python (rows + NumPy damped
    least squares, value): it must give the compiled tick's command."""
    ex = _example()
    compiled = ex.controller(Robot.from_name("ur5"), Q0, True)
    reference = ex.controller(Robot.from_name("ur5"), Q0, True)
    reference.requested_implementation, reference.implementation = "reference", "reference"
    plant = sim.KinematicPlant(Q0, np.zeros(6), 0.01, "acceleration")
    for k in range(60):
        scene = _moving_goal(0.01 * k)
        out = compiled.tick(plant.q, plant.v, scene)
        ref = reference.tick(plant.q, plant.v, scene)
        np.testing.assert_allclose(out.command, ref.command, rtol=0, atol=1e-9)
        np.testing.assert_allclose(out.objective_values, ref.objective_values, rtol=0, atol=1e-12)
        plant.step(out.command)
    assert reference.implementation == "reference"


class _PythonOnlyTask(tasks.Task):
    """A task with NumPy terms only (no compiled form)."""

    def __init__(self) -> None:
        super().__init__("python-only", 10.0, 5.0)

    def terms(self, robot, scene):
        e = np.zeros(1)
        return tasks.TaskTerms(e, np.zeros((1, robot.nv)), e, e)


def _with(task: tasks.Task, implementation: str) -> SoftPriorityController:
    reach = tasks.FramePositionTask("reach", "tool0", "goal", 25, 10)
    return SoftPriorityController(Robot.from_name("ur5"), [reach, task], [g.Objective(g.TargetDistance("tool0", "goal"))],
                                  [], QPTuner(), dt=0.01, implementation=implementation)  # fmt: skip


def test_a_task_without_a_compiled_form_ticks_on_the_reference_path_saying_why() -> None:
    ctrl = _with(_PythonOnlyTask(), "auto")
    with pytest.warns(SoftprioWarning, match="python-only"):
        ctrl.tick(Q0, np.zeros(6), _moving_goal(0.0))
    assert ctrl.implementation.startswith("reference (") and "_PythonOnlyTask" in ctrl.implementation
    with pytest.raises(NotCompilableError, match="python-only"):
        _with(_PythonOnlyTask(), "compiled").tick(Q0, np.zeros(6), _moving_goal(0.0))
    with pytest.raises(ValueError, match="implementation"):
        _with(_PythonOnlyTask(), "fastest")


def test_a_user_kind_without_a_numba_rows_function_is_refused_by_name() -> None:
    from softprio.encoding import USER, CompiledForm

    class Broken(_PythonOnlyTask):
        rows = staticmethod(lambda *args: 0)  # a Python function: cannot be called from the tick

        def compiled_form(self, slots):
            return CompiledForm(USER)

    with pytest.raises(NotCompilableError, match="Broken"):
        _with(Broken(), "compiled").tick(Q0, np.zeros(6), _moving_goal(0.0))


def test_the_controller_class_ticks_compiled_by_default_and_equals_the_reference() -> None:
    auto = _with(tasks.PostureTask("posture", Q0.copy(), kp=25, kd=10), "auto")
    ref = _with(tasks.PostureTask("posture", Q0.copy(), kp=25, kd=10), "reference")
    with warnings.catch_warnings():
        warnings.simplefilter("error", SoftprioWarning)  # no fallback warning on the default path
        a = _run(auto, 100)
    b = _run(ref, 100)
    assert auto.implementation == "compiled" and ref.implementation == "reference"
    for (ca, aa, _), (cb, ab, _) in zip(a, b, strict=True):
        np.testing.assert_allclose(ca, cb, rtol=0, atol=1e-9)
        np.testing.assert_allclose(aa, ab, rtol=0, atol=1e-9)


class _PythonHeight(g.GlobalFunction):
    """g = z [m] of a frame, in NumPy only (no compiled form: evaluated in Python each tick)."""

    kind = "python_height"

    def __init__(self, frame: str) -> None:
        self.frame, self.name = frame, f"height_{frame}"

    def bind(self, robot, scene) -> None:
        self._k = robot.track(self.frame)

    def evaluate(self, robot, scene) -> g.Evaluation:
        return g.Evaluation(float(robot.position[self._k, 2]), robot.jacobian[self._k, 2].copy(), 0.0)

    def error(self, robot, scene) -> float:
        return abs(float(robot.position[self._k, 2]))


def test_a_function_without_a_compiled_form_is_evaluated_in_python_within_the_compiled_tick() -> None:
    def make(implementation: str) -> SoftPriorityController:
        reach = tasks.FramePositionTask("reach", "tool0", "goal", 25, 10)
        posture = tasks.PostureTask("posture", Q0.copy(), kp=25, kd=10)
        objectives = [g.Objective(g.TargetDistance("tool0", "goal")), g.Objective(_PythonHeight("tool0"), weight=0.2)]
        return SoftPriorityController(Robot.from_name("ur5"), [reach, posture], objectives, [], QPTuner(), dt=0.01,
                                      implementation=implementation)  # fmt: skip

    auto = make("auto")
    a, b = _run(auto, 80), _run(make("reference"), 80)
    assert auto.implementation == "compiled"
    for (ca, _, oa), (cb, _, ob) in zip(a, b, strict=True):
        np.testing.assert_allclose(ca, cb, rtol=0, atol=1e-9)
        np.testing.assert_allclose(oa, ob, rtol=0, atol=1e-12)
