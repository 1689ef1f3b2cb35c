"""Each sub-task alone (α = 1) drives its error to zero with the k_p/k_d dynamics of eq. 4
(acceleration level) or ė = −k_p e (velocity level), compared with the analytic solution."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from softprio.controller import SoftPriorityController
from softprio.limits import LimitSettings
from softprio.robot import Robot
from softprio.scene import Scene
from softprio.sim import KinematicPlant
from softprio.tasks import (
    AxisAlignmentTask,
    FramePositionTask,
    GazeTask,
    JointDampingTask,
    OrientationTask,
    PostureTask,
    RepulsionTask,
    Task,
)
from softprio.tuners import FixedWeights

Q0 = np.array([-2.8, -2.0, -1.15, 0.3, 0.4, 0.2])
DT = 1e-3
NO_LIMITS = LimitSettings(False, False, False, False)


def simulate(
    robot: Robot, task: Task, scene: Scene, level: str, seconds: float, v0: np.ndarray | None = None
) -> tuple[np.ndarray, list[np.ndarray], KinematicPlant]:
    ctrl = SoftPriorityController(robot, [task], [], [], FixedWeights(), DT, level, NO_LIMITS)
    plant = KinematicPlant(Q0, np.zeros(6) if v0 is None else v0, DT, level)
    ctrl.bind(scene)
    times, errors = [], []
    for k in range(round(seconds / DT) + 1):
        robot.update(plant.q, plant.v)
        times.append(k * DT)
        errors.append(np.array(task.terms(robot, scene).error))
        out = ctrl.tick(plant.q.copy(), plant.v.copy(), scene)
        plant.step(out.command)
    return np.array(times), errors, plant


def second_order(e0: np.ndarray, t: np.ndarray, kp: float, kd: float) -> np.ndarray:
    """Solution of ë + k_d ė + k_p e = 0 from rest (distinct real roots or a double root)."""
    disc = kd * kd - 4 * kp
    if abs(disc) < 1e-12:
        w = kd / 2
        shape = (1 + w * t) * np.exp(-w * t)
    else:
        r1, r2 = (-kd + np.sqrt(disc)) / 2, (-kd - np.sqrt(disc)) / 2
        shape = (r2 * np.exp(r1 * t) - r1 * np.exp(r2 * t)) / (r2 - r1)
    return shape[:, None] * e0[None, :]


def goal_near_tool(robot: Robot, offset: np.ndarray) -> Scene:
    p = robot.frame_placement(Q0, "tool0").translation
    return Scene({"goal": (p + offset, np.zeros(3))}, {})


@pytest.mark.parametrize("kp,kd", [(25.0, 10.0), (16.0, 10.0)], ids=["critical", "overdamped"])
def test_frame_position_second_order(ur5: Robot, kp: float, kd: float) -> None:
    scene = goal_near_tool(ur5, np.array([0.04, -0.05, 0.03]))
    task = FramePositionTask("pos", "tool0", "goal", kp, kd, damping=1e-4)
    t, e, _ = simulate(ur5, task, scene, "acceleration", 4.0)
    e = np.array(e)
    ref = second_order(e[0], t, kp, kd)
    assert np.abs(e - ref).max() < 2e-3 * np.linalg.norm(e[0])
    assert np.linalg.norm(e[-1]) < 1e-3


def test_frame_position_velocity_level(ur5: Robot) -> None:
    scene = goal_near_tool(ur5, np.array([-0.05, 0.03, 0.04]))
    task = FramePositionTask("pos", "tool0", "goal", 5.0, 0.0, damping=1e-4)
    t, e, _ = simulate(ur5, task, scene, "velocity", 1.5)
    e = np.array(e)
    ref = np.exp(-5.0 * t)[:, None] * e[0]
    assert np.abs(e - ref).max() < 1e-2 * np.linalg.norm(e[0])


def test_posture_with_mask(ur5: Robot) -> None:
    ref_q = Q0 + np.array([0.3, -0.2, 0.25, 0.5, 0.0, 0.0])
    task = PostureTask("posture", ref_q, 25.0, 10.0, mask=[1, 1, 1, 0, 1, 1])
    t, e, plant = simulate(ur5, task, Scene(), "acceleration", 2.0)
    e = np.array(e)
    # e is the masked error; the masked-out joint 4 never moves.
    ref = second_order(e[0], t, 25.0, 10.0)
    assert np.abs(e - ref).max() < 1e-3 * np.abs(e[0]).max()
    assert plant.q[3] == Q0[3]


def test_axis_alignment_converges(ur5: Robot) -> None:
    z0 = ur5.frame_placement(Q0, "tool0").rotation[:, 2]
    axis = np.cross(z0, [1.0, 0.0, 0.0])
    goal = pin.AngleAxis(0.8, axis / np.linalg.norm(axis)).matrix() @ z0
    task = AxisAlignmentTask("axis", "tool0", "z", goal, 25.0, 10.0, damping=1e-4)
    t, e, _ = simulate(ur5, task, Scene(), "acceleration", 3.0)
    theta = 2 * np.arcsin(np.linalg.norm(e, axis=1) / 2)  # |a − a*| = 2 sin(θ/2)
    assert theta[0] == pytest.approx(0.8)
    ref = second_order(np.array([0.8]), t, 25.0, 10.0)[:, 0]
    # The law shapes the chord a − a*, whose component along a is not controllable, so θ
    # follows the k_p/k_d response only approximately (within 4 % of θ₀ here).
    assert np.abs(theta - ref).max() < 0.04 * 0.8
    assert theta[-1] < 1e-4


def test_gaze_tracks_a_moving_target(ur5: Robot) -> None:
    """The tool's z axis turns to a point 0.6 m away and keeps looking at it while the
    point moves at 5 cm/s (the law's ∂e/∂t feed-forward), to 1e-3 of the chord."""
    tool = ur5.frame_placement(Q0, "tool0")
    side = tool.rotation[:, 0]
    start = tool.translation + 0.6 * (0.8 * tool.rotation[:, 2] + 0.6 * side)
    velocity = np.array([0.0, 0.05, 0.0])
    task = GazeTask("gaze", "tool0", "z", "goal", 25.0, 10.0, damping=1e-4)
    ctrl = SoftPriorityController(ur5, [task], [], [], FixedWeights(), DT, "acceleration", NO_LIMITS)
    plant = KinematicPlant(Q0, np.zeros(6), DT, "acceleration")
    errors = []
    for k in range(3001):
        scene = Scene({"goal": (start + velocity * k * DT, velocity)}, {})
        out = ctrl.tick(plant.q.copy(), plant.v.copy(), scene)
        errors.append(np.linalg.norm(task.terms(ur5, scene).error))
        plant.step(out.command)
    assert errors[0] > 0.5  # starts ~37° off
    assert max(errors[-1000:]) < 1e-3


def test_orientation_second_order(ur5: Robot) -> None:
    target = ur5.frame_placement(Q0, "tool0").rotation @ pin.rpy.rpyToMatrix(0.15, -0.1, 0.2)
    task = OrientationTask("orient", "tool0", target, 25.0, 10.0, damping=1e-4)
    t, e, _ = simulate(ur5, task, Scene(), "acceleration", 2.0)
    e = np.array(e)
    ref = second_order(e[0], t, 25.0, 10.0)
    # The neglected J̇_e ω term is second order in error × velocity: a few % here.
    assert np.abs(e - ref).max() < 5e-2 * np.linalg.norm(e[0])
    assert np.linalg.norm(e[-1]) < 1e-3


def test_repulsion_pushes_to_activation_distance(ur5: Robot) -> None:
    p4 = ur5.frame_placement(Q0, "wrist_1_joint").translation
    scene = Scene({}, {"ball": (p4 + np.array([0.05, 0.0, 0.0]), np.zeros(3))})
    task = RepulsionTask("repel", "wrist_1_joint", "ball", 0.15, 25.0, 10.0)
    _, e, plant = simulate(ur5, task, scene, "acceleration", 2.0)
    assert e[0][0] == pytest.approx(0.05 - 0.15)
    ur5.update(plant.q, plant.v)
    d = np.linalg.norm(ur5.frame_placement(plant.q, "wrist_1_joint").translation - scene.obstacles["ball"][0])
    assert d == pytest.approx(0.15, abs=2e-3)


def test_repulsion_is_zero_outside(ur5: Robot) -> None:
    p4 = ur5.frame_placement(Q0, "wrist_1_joint").translation
    scene = Scene({}, {"ball": (p4 + np.array([0.3, 0.0, 0.0]), np.zeros(3))})
    task = RepulsionTask("repel", "wrist_1_joint", "ball", 0.15, 25.0, 10.0)
    task.bind(ur5, scene)
    ur5.update(Q0, np.ones(6))
    assert not task.acceleration(ur5, scene).any()
    assert not task.velocity(ur5, scene).any()


def test_damping_brakes_exponentially(ur5: Robot) -> None:
    task = JointDampingTask("damp", 4.0)
    v0 = np.array([0.5, -0.4, 0.3, 0.2, -0.1, 0.6])
    ctrl = SoftPriorityController(ur5, [task], [], [], FixedWeights(), DT, "acceleration", NO_LIMITS)
    plant = KinematicPlant(Q0, v0, DT, "acceleration")
    for _ in range(1000):
        plant.step(ctrl.tick(plant.q.copy(), plant.v.copy(), Scene()).command)
    # Explicit Euler of v̇ = −k v over 1 s: (1 − kΔt)^1000.
    np.testing.assert_allclose(plant.v, v0 * (1 - 4.0 * DT) ** 1000, rtol=1e-9)


def test_variable_damping_matches_the_svd_form_and_the_compiled_inverse() -> None:
    """Near a singularity λ² = λ₀² + λ_max²(1 − σ²/ε²): checked against the SVD form of the damped
    inverse, Σ σ_i/(σ_i² + λ²) v_i u_iᵀ, and against the compiled tick's own inverse."""
    from softprio.fast.dense import dls_column
    from softprio.linalg import damped_least_squares

    rng = np.random.default_rng(4)
    for trial in range(50):
        m = 1 + trial % 3
        J = rng.normal(size=(m, 6))
        U, S, Vt = np.linalg.svd(J, full_matrices=False)
        S[-1] = rng.uniform(0.0, 0.3)  # sometimes below the threshold, sometimes not
        J = (U * S) @ Vt
        rhs = rng.normal(size=m)
        lam0, lam_max, eps = 0.01, 0.1, 0.15
        lam2 = lam0**2 + (lam_max**2 * (1 - S[-1] ** 2 / eps**2) if S[-1] < eps else 0.0)
        expected = Vt.T @ (S / (S**2 + lam2) * (U.T @ rhs))
        got = damped_least_squares(J, rhs, lam0, lam_max, eps)
        np.testing.assert_allclose(got, expected, atol=1e-10 * (1 + np.abs(expected).max()))
        out = np.zeros(6)
        dls_column(np.ascontiguousarray(J), m, rhs.copy(), lam0, lam_max, eps, out)
        np.testing.assert_allclose(-out, got, atol=1e-12 * (1 + np.abs(got).max()))
        if S[-1] >= eps:  # away from singularities: the fixed damping, exactly
            np.testing.assert_allclose(got, damped_least_squares(J, rhs, lam0), atol=1e-14)
