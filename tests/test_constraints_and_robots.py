"""Equality constraints, and robots other than the UR5."""

from __future__ import annotations

import numpy as np
import pytest

from softprio.controller import SoftPriorityController
from softprio.errors import UnknownFrameError, UnknownRobotError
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


def test_multi_dof_joints_are_refused_clearly() -> None:
    """A floating base is a 6-DoF joint: refused, naming it and how to fix it in place."""
    with pytest.raises(UnknownRobotError, match=r"root_joint.*locked_joints"):
        Robot.from_name("talos")


def test_talos_upper_body_with_locked_joints() -> None:
    """Locking the free flyer and the legs gives a fixed-base 20-DoF Talos upper body whose
    frames sit where they are in the full model at the reference posture."""
    import pinocchio as pin
    from example_robot_data.robots_loader import load_full

    upper = Robot.from_name("talos", locked_joints=["root_joint", "leg_*"])
    assert upper.nv == 20 and all(not n.startswith("leg") for n in upper.joint_names)
    full, q_ref, _, _ = load_full("talos")
    data = full.model.createData()
    pin.framesForwardKinematics(full.model, data, q_ref)
    q_upper = np.array([q_ref[full.model.joints[full.model.getJointId(n)].idx_q] for n in upper.joint_names])
    for frame in ("gripper_left_base_link", "head_2_link"):
        np.testing.assert_allclose(
            upper.frame_placement(q_upper, frame).translation,
            data.oMf[full.model.getFrameId(frame)].translation,
            atol=1e-9,
        )
    with pytest.raises(UnknownFrameError, match="wing_"):
        Robot.from_name("talos", locked_joints=["wing_*"])
