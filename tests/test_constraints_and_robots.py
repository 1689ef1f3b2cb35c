"""Equality constraints, and robots other than the UR5."""

from __future__ import annotations

import numpy as np
import pytest

from softprio.controller import SoftPriorityController
from softprio.errors import UnknownRobotError
from softprio.objectives import Constraint, TargetDistance
from softprio.robot import Robot
from softprio.scene import Scene
from softprio.sim import KinematicPlant
from softprio.tasks import FramePositionTask, JointDampingTask, PostureTask
from softprio.tuners import QPTuner


def test_equality_constraint_is_tracked(ur5: Robot) -> None:
    """g = ‖p − p*‖ = 0.25 m as an equality: the distance converges to the bound as
    ġ = −k (g − b) prescribes, with the weights as the only freedom."""
    q0 = np.array([-2.8, -2.0, -1.15, 0.3, 0.4, 0.2])
    p0 = ur5.frame_placement(q0, "tool0").translation
    scene = Scene({"goal": (p0 + np.array([0.1, -0.1, -0.1]), np.zeros(3))}, {})
    tasks = [
        FramePositionTask("reach", "tool0", "goal", 25.0, 10.0),
        PostureTask("posture", q0 + np.array([0.4, 0.3, -0.3, 0, 0, 0]), 25.0, 10.0),
        JointDampingTask("damping", 10.0),
    ]
    con = Constraint(TargetDistance("tool0", "goal"), bound=0.25, gain=2.0, kind="equality")
    ctrl = SoftPriorityController(ur5, tasks, [], [con], QPTuner(q_rule="fixed", q_fixed=1e-3), 0.01)
    plant = KinematicPlant(q0, np.zeros(6), 0.01, "acceleration")
    values, statuses = [], []
    for _ in range(400):
        out = ctrl.tick(plant.q.copy(), plant.v.copy(), scene)
        plant.step(out.command)
        values.append(out.constraint_values[0])
        statuses.append(out.result.status)
    assert values[0] == pytest.approx(np.sqrt(0.03))
    assert abs(values[-1] - 0.25) < 2e-3
    assert statuses.count("relaxed") < 20


def test_panda_by_name_runs_a_tick() -> None:
    panda = Robot.from_name("panda")
    assert panda.nv == 9
    q = (panda.limits.q_min + panda.limits.q_max) / 2
    p = panda.frame_placement(q, "panda_hand").translation
    scene = Scene({"goal": (p + np.array([0.05, 0.0, -0.05]), np.zeros(3))}, {})
    ctrl = SoftPriorityController(
        panda,
        [FramePositionTask("reach", "panda_hand", "goal", 25.0, 10.0), PostureTask("posture", q, 5.0, 4.0)],
        [],
        [],
        QPTuner(q_rule="fixed"),
        0.01,
    )
    out = ctrl.tick(q, np.zeros(9), scene)
    assert out.command.shape == (9,) and np.isfinite(out.command).all()


def test_continuous_joints_are_refused_clearly() -> None:
    with pytest.raises(UnknownRobotError, match="continuous"):
        Robot.from_name("kinova")
