"""What the IK peers (``pink``, ``mink``) share: the costs and targets their frame tasks take from
a softprio scenario, the braking fallback, and the tick's record."""

from __future__ import annotations

import time

import numpy as np
import pinocchio as pin

from softprio.controller import SoftPriorityController, TickOutput
from softprio.errors import ScenarioError
from softprio.objectives import AxisAlignment, TargetDistance
from softprio.robot import Robot
from softprio.scene import Scene
from softprio.tasks import (
    AxisAlignmentTask,
    FramePoseTask,
    FramePositionTask,
    JointDampingTask,
    OrientationTask,
    PostureTask,
)
from softprio.tuners import TuningResult

#: Cost of a posture task [cost/rad]: a regulariser, as in Pink's own examples (1e-3). With 1.0,
#: one radian of posture error weighs as much as one metre of position error and the tool of
#: paper-static-whole-arm stopped 0.47 m short.
POSTURE_COST = 1e-3
#: Cost of a joint damping task [cost/(rad/s)], also a regulariser.
DAMPING_COST = 1e-4


#: softprio tasks an IK peer maps to a frame task.
FRAME_TASKS = FramePositionTask | FramePoseTask | OrientationTask | AxisAlignmentTask


def require(module: str, missing: str):
    """The peer's library, imported on first use (importing softprio does not need it);
    ``missing`` is the error when it is not installed (name the extra to install)."""
    import importlib

    try:
        return importlib.import_module(module)
    except ImportError as exc:
        raise ScenarioError(missing) from exc


def map_tasks(base: SoftPriorityController, peer: str, frame, posture, damping) -> list[tuple[object, object]]:
    """(peer task, softprio task) for each of the scenario's tasks, in order, built by the peer's
    constructors ``frame(task, position_cost, orientation_cost, gain)``, ``posture(task, gain)``
    and ``damping(task)`` (costs from :func:`frame_costs`, gains from :func:`task_gain`); any
    other task type has no counterpart and raises, naming it. ``peer``: the library's name as
    written (``Pink``, ``mink``); the method is its lower case."""
    mapped = []
    for task in base.tasks:
        gain = task_gain(task, base.dt)
        if isinstance(task, FRAME_TASKS):
            t = frame(task, *frame_costs(base, task), gain)
        elif isinstance(task, PostureTask):
            t = posture(task, gain)
        elif isinstance(task, JointDampingTask):
            t = damping(task)
        else:
            raise ScenarioError(
                f"method {peer.lower()}: task {task.name!r} ({type(task).__name__}) has no {peer} "
                "counterpart; remove it or use another method"
            )
        mapped.append((t, task))
    return mapped


def task_gain(task, dt: float) -> float:
    """The fraction of its error a first-order IK task corrects per step: softprio's
    velocity-level law q̇ = −k_p J⁺ e corrects k_p Δt of it."""
    return float(min(1.0, task.kp * dt)) if task.kp > 0 else 1.0


def frame_costs(base: SoftPriorityController, task) -> tuple[float, float | np.ndarray]:
    """(position cost, orientation cost) of a frame task: the weight of the scenario's
    objective on that frame (1 without one); an axis task leaves the twist about its axis free."""
    if isinstance(task, FramePositionTask):
        weights = [o.weight for o in base.objectives
                   if isinstance(o.function, TargetDistance) and o.function.frame == task.frame]  # fmt: skip
        return (weights[0] if weights else 1.0), 0.0
    if isinstance(task, AxisAlignmentTask):
        weights = [o.weight for o in base.objectives if isinstance(o.function, AxisAlignment)
                   and (o.function.frame, o.function.axis) == (task.frame, task.axis)]  # fmt: skip
        cost = np.full(3, weights[0] if weights else 1.0)
        cost[task.axis] = 0.0
        return 0.0, cost
    return (1.0 if isinstance(task, FramePoseTask) else 0.0), 1.0


def aligning_rotation(current: np.ndarray, axis: int, direction: np.ndarray) -> np.ndarray:
    """The rotation nearest to ``current`` whose column ``axis`` is ``direction``."""
    a = current[:, axis]
    w = np.cross(a, direction)
    s, c = np.linalg.norm(w), float(a @ direction)
    if s < 1e-12:
        if c > 0:
            return current.copy()
        # Opposite: half a turn about any axis perpendicular to a.
        perp = np.cross(a, np.eye(3)[np.argmin(np.abs(a))])
        return pin.AngleAxis(np.pi, perp / np.linalg.norm(perp)).matrix() @ current
    return pin.AngleAxis(np.arctan2(s, c), w / s).matrix() @ current


def frame_target(task, robot: Robot, scene: Scene) -> tuple[np.ndarray, np.ndarray] | None:
    """The world placement (R, p) a peer's frame task chases for a softprio task, at the
    current kinematics; None for a task that is not a frame task."""
    if not isinstance(task, FramePositionTask | FramePoseTask | OrientationTask | AxisAlignmentTask):
        return None
    k = robot.track(task.frame)
    if isinstance(task, FramePositionTask):
        return robot.rotation[k].copy(), np.asarray(scene.targets[task.target][0], dtype=float)
    if isinstance(task, FramePoseTask):
        return np.asarray(task.target_rotation), np.asarray(scene.targets[task.target][0], dtype=float)
    if isinstance(task, OrientationTask):
        return np.asarray(task.target_rotation), robot.position[k].copy()
    return aligning_rotation(robot.rotation[k], task.axis, task.direction), robot.position[k].copy()


def evaluations(base: SoftPriorityController, scene: Scene) -> tuple[np.ndarray, ...]:
    """Objective values g_o and errors, constraint values g_c and margins b − g at the current
    kinematics, for a peer tick's record."""
    robot = base.robot
    obj = np.array([o.function.evaluate(robot, scene).value for o in base.objectives])
    err = np.array([o.function.error(robot, scene) for o in base.objectives])
    con = np.array([c.function.evaluate(robot, scene).value for c in base.constraints])
    margins = np.array([c.bound for c in base.constraints]) - con if con.size else con
    return obj, err, con, margins


def finish_tick(
    base: SoftPriorityController,
    scene: Scene,
    v: np.ndarray,
    velocity: np.ndarray | None,
    solve_time: float,
    start: float,
    fallback: bool,
    counts: dict[str, int],
) -> TickOutput:
    """The tick's output from a peer's joint velocity (None when its IK had no solution): a
    missing or non-finite velocity brakes at the acceleration limit (status ``fallback``); the
    command is the velocity, or (q̇_peer − q̇)/Δt at acceleration level; objectives and margins
    are softprio's at the current kinematics. α is 1 (a peer's costs do not change)."""
    robot, dt = base.robot, base.dt
    status = "fixed"
    if velocity is None or not np.isfinite(velocity).all():
        a_max = robot.limits.a_max * dt
        velocity, status = v - np.clip(v, -a_max, a_max), "fallback"
    counts[status] = counts.get(status, 0) + 1
    command = velocity if base.motion_level == "velocity" else (velocity - v) / dt
    obj, err, con, margins = evaluations(base, scene)
    alpha = np.ones(base.n_weights)
    result = TuningResult(alpha.copy(), status, 0.0, solve_time)
    return TickOutput(command, alpha, result, obj, err, con, margins, fallback, time.perf_counter() - start, command)
