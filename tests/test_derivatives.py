"""Every task Jacobian, drift (J̇q̇ and time terms), ∂e/∂t and every ∂g/∂q, ∂g/∂t against
central finite differences, with targets and obstacles moving at constant velocity."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from softprio.objectives import (
    AxisAlignment,
    Clearance,
    GazeAlignment,
    GlobalFunction,
    PoseDistance,
    SegmentClearance,
    TargetDistance,
)
from softprio.robot import Robot
from softprio.scene import Scene
from softprio.tasks import (
    AxisAlignmentTask,
    FramePoseTask,
    FramePositionTask,
    GazeTask,
    OrientationTask,
    PostureTask,
    RepulsionTask,
    Task,
    TaskTerms,
)

H = 1e-6
P_T, V_T = np.array([0.5, -0.3, 0.3]), np.array([0.1, -0.2, 0.05])
P_O, V_O = np.array([0.3, 0.2, 0.4]), np.array([-0.15, 0.1, 0.2])


def scene_at(s: float) -> Scene:
    """Target and obstacle in uniform motion; s is time [s]."""
    return Scene({"goal": (P_T + V_T * s, V_T)}, {"ball": (P_O + V_O * s, V_O)})


def states(rng: np.random.Generator, n: int = 4) -> list[tuple[np.ndarray, np.ndarray]]:
    return [(rng.uniform(-2.5, 2.5, 6), rng.normal(0, 1.0, 6)) for _ in range(n)]


def make_tasks(robot: Robot) -> list[Task]:
    target_rot = pin.rpy.rpyToMatrix(0.3, -0.4, 1.1)
    return [
        FramePositionTask("pos", "tool0", "goal", 1.0, 1.0),
        FramePositionTask("pos_joint", "wrist_1_joint", "goal", 1.0, 1.0),
        AxisAlignmentTask("axis", "tool0", "x", [0.0, 1.0, 0.0], 1.0, 1.0),
        AxisAlignmentTask("axis_z", "wrist_2_link", "z", [0.3, 0.1, -1.0], 1.0, 1.0),
        OrientationTask("orient", "tool0", target_rot, 1.0, 1.0),
        PostureTask("posture", np.array([0.1, -1.0, 1.0, 0.0, 0.5, 0.0]), 1.0, 1.0, mask=[1, 1, 0, 1, 0, 1]),
        RepulsionTask("repel", "wrist_1_joint", "ball", distance=10.0, kp=1.0, kd=1.0),
        GazeTask("gaze", "tool0", "z", "goal", 1.0, 1.0),
        FramePoseTask("pose", "tool0", "goal", target_rot, 1.0, 1.0),
    ]


def task_ids() -> list[str]:
    return ["pos", "pos_joint", "axis", "axis_z", "orient", "posture", "repel", "gaze", "pose"]


def _terms(task: Task, robot: Robot, q: np.ndarray, v: np.ndarray, s: float) -> TaskTerms:
    robot.update(q, v)
    # Terms may be views into the robot's per-tick arrays: copy before the next update.
    return TaskTerms(*(np.array(x) for x in task.terms(robot, scene_at(s))))


@pytest.mark.parametrize("index", range(9), ids=task_ids())
def test_task_jacobian(ur5: Robot, rng: np.random.Generator, index: int) -> None:
    task = make_tasks(ur5)[index]
    task.bind(ur5, scene_at(0.0))
    for q, v in states(rng):
        dq = rng.normal(size=6)
        jac = _terms(task, ur5, q, v, 0.0).jacobian
        fd = (_terms(task, ur5, q + H * dq, v, 0.0).error - _terms(task, ur5, q - H * dq, v, 0.0).error) / (2 * H)
        np.testing.assert_allclose(jac @ dq, fd, atol=1e-6)


@pytest.mark.parametrize(
    "index", [0, 1, 2, 3, 5, 6, 7], ids=["pos", "pos_joint", "axis", "axis_z", "posture", "repel", "gaze"]
)
def test_task_drift_and_time_derivative(ur5: Robot, rng: np.random.Generator, index: int) -> None:
    """d/dt ė along q(s) = q + v s with q̈ = 0 equals the drift; ∂e/∂t by time differences."""
    task = make_tasks(ur5)[index]
    task.bind(ur5, scene_at(0.0))
    for q, v in states(rng):
        terms = _terms(task, ur5, q, v, 0.0)

        def e_dot(s: float, q: np.ndarray = q, v: np.ndarray = v) -> np.ndarray:
            t = _terms(task, ur5, q + v * s, v, s)
            return t.jacobian @ v + t.error_rate

        np.testing.assert_allclose(terms.drift, (e_dot(H) - e_dot(-H)) / (2 * H), atol=2e-5)
        de_dt = (_terms(task, ur5, q, v, H).error - _terms(task, ur5, q, v, -H).error) / (2 * H)
        np.testing.assert_allclose(terms.error_rate, de_dt, atol=1e-6)


def test_orientation_drift_exact_at_target(ur5: Robot, rng: np.random.Generator) -> None:
    """At R = R* the neglected J̇_e ω term vanishes (∝ ω × ω), so the drift is exact there."""
    for q, v in states(rng, 3):
        target = ur5.frame_placement(q, "tool0").rotation
        task = OrientationTask("orient", "tool0", target, 1.0, 1.0)
        task.bind(ur5, scene_at(0.0))
        drift = _terms(task, ur5, q, v, 0.0).drift

        def e_dot(s: float, task: Task = task, q: np.ndarray = q, v: np.ndarray = v) -> np.ndarray:
            return _terms(task, ur5, q + v * s, v, s).jacobian @ v

        np.testing.assert_allclose(drift, (e_dot(H) - e_dot(-H)) / (2 * H), atol=2e-5)


FUNCTIONS: list[tuple[str, GlobalFunction]] = [
    ("distance_norm", TargetDistance("tool0", "goal", "norm")),
    ("distance_half_squared", TargetDistance("tool0", "goal", "half_squared")),
    ("alignment", AxisAlignment("tool0", "x", [0.0, -1.0, 0.0])),
    ("clearance_tool", Clearance("tool0", "ball")),
    ("clearance_joint4", Clearance("wrist_1_joint", "ball")),
    ("segment_forearm", SegmentClearance("elbow_joint", "wrist_1_joint", "ball", radius=0.05)),
    ("segment_wrist", SegmentClearance("wrist_2_joint", "tool0", "ball")),
    ("gaze", GazeAlignment("tool0", "z", "goal")),
    ("pose_norm", PoseDistance("tool0", "goal", pin.rpy.rpyToMatrix(0.3, -0.4, 1.1), 0.2)),
    ("pose_half_squared", PoseDistance("tool0", "goal", pin.rpy.rpyToMatrix(0.3, -0.4, 1.1), 0.2, "half_squared")),
]


@pytest.mark.parametrize("function", [f for _, f in FUNCTIONS], ids=[n for n, _ in FUNCTIONS])
def test_global_function_gradient_and_rate(ur5: Robot, rng: np.random.Generator, function: GlobalFunction) -> None:
    function.bind(ur5, scene_at(0.0))

    def value(q: np.ndarray, s: float) -> float:
        ur5.update(q, np.zeros(6))
        return function.evaluate(ur5, scene_at(s)).value

    for q, _ in states(rng):
        ur5.update(q, np.zeros(6))
        ev = function.evaluate(ur5, scene_at(0.0))
        dq = rng.normal(size=6)
        fd_q = (value(q + H * dq, 0.0) - value(q - H * dq, 0.0)) / (2 * H)
        fd_t = (value(q, H) - value(q, -H)) / (2 * H)
        assert ev.gradient @ dq == pytest.approx(fd_q, abs=1e-6)
        assert ev.rate == pytest.approx(fd_t, abs=1e-6)


def test_robot_drift_is_jdot_qdot(ur5: Robot, rng: np.random.Generator) -> None:
    """The cached J̇q̇ of a tracked frame equals d/dt of its Jacobian times q̇."""
    k = ur5.track("forearm_link")
    for q, v in states(rng):
        ur5.update(q + H * v, v)
        j_plus = ur5.jacobian[k].copy()
        ur5.update(q - H * v, v)
        j_minus = ur5.jacobian[k].copy()
        ur5.update(q, v)
        np.testing.assert_allclose(ur5.drift[k], (j_plus - j_minus) / (2 * H) @ v, atol=2e-5)
        np.testing.assert_allclose(ur5.velocity[k], ur5.jacobian[k] @ v, atol=1e-12)
