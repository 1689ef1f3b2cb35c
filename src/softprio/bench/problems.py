"""Synthetic tuning problems of any size, for the scaling and Table I suites.

Size n_t is reached by adding, to the paper's three UR5 tasks, position tasks on other
frames of the arm (to random reachable targets) and posture tasks with random references
and masks. The objectives (distance, alignment) and the clearance constraint stay those
of the paper, so the QP has n_t weights and 1 + 3·nv rows.
"""

from __future__ import annotations

import numpy as np

from softprio.controller import Controller, SoftPriorityController
from softprio.objectives import AxisAlignment, Clearance, Constraint, Objective, TargetDistance
from softprio.robot import Robot
from softprio.scene import Scene
from softprio.tasks import AxisAlignmentTask, FramePositionTask, PostureTask, Task
from softprio.tuners import QPTuner, WeightTuner

#: Robots of the scaling suite: (example-robot-data name, locked joints, end frame, frames for extra tasks)
ROBOTS = {
    "ur5": ("ur5", None, "tool0", ["wrist_3_link", "wrist_2_joint", "wrist_1_joint", "forearm_link"]),
    "panda": ("panda", None, "panda_hand", ["panda_link7", "panda_link6", "panda_link5", "panda_link4"]),
    "talos-upper": (
        "talos",
        ["root_joint", "leg_*"],
        "gripper_left_base_link",
        ["gripper_right_base_link", "arm_left_5_link", "arm_right_5_link", "head_2_link", "arm_left_3_link"],
    ),
}


def make_controller(
    robot_key: str, n_tasks: int, seed: int = 0, tuner: WeightTuner | None = None, dt: float = 0.01
) -> tuple[SoftPriorityController, Scene, np.random.Generator]:
    """A controller with n_tasks weights on the robot, and the scene it runs in."""
    name, locked, end, extra_frames = ROBOTS[robot_key]
    robot = Robot.from_name(name, locked_joints=locked)
    rng = np.random.default_rng(seed)
    lim = robot.limits
    mid = 0.5 * (np.maximum(lim.q_min, -3.0) + np.minimum(lim.q_max, 3.0))
    p_end = robot.frame_placement(mid, end).translation
    targets = {"goal": (p_end + np.array([0.1, -0.15, -0.1]), np.zeros(3))}
    tasks: list[Task] = [
        FramePositionTask("position", end, "goal", 25.0, 10.0),
        AxisAlignmentTask("orientation", end, "x", [0.0, 1.0, 0.0], 25.0, 10.0),
    ]
    if n_tasks >= 3:
        tasks.append(PostureTask("posture", mid, 25.0, 10.0))
    k = 0
    while len(tasks) < n_tasks:
        if k % 2 == 0:
            frame = extra_frames[(k // 2) % len(extra_frames)]
            tname = f"target{k}"
            p = robot.frame_placement(mid, frame).translation + rng.normal(0.0, 0.05, 3)
            targets[tname] = (p, np.zeros(3))
            tasks.append(FramePositionTask(f"position{k}", frame, tname, 25.0, 10.0))
        else:
            ref = mid + rng.normal(0.0, 0.3, robot.nv)
            mask = rng.random(robot.nv) < 0.6
            tasks.append(PostureTask(f"posture{k}", ref, 25.0, 10.0, mask=mask))
        k += 1
    obstacles = {"ball": (p_end + np.array([0.05, -0.08, -0.05]) + np.array([0.0, 0.0, 0.12]), np.zeros(3))}
    objectives = [
        Objective(TargetDistance(end, "goal"), 1.0),
        Objective(AxisAlignment(end, "x", [0.0, -1.0, 0.0]), 0.39),
    ]
    constraints = [Constraint(Clearance(end, "ball"), -0.1, 4.0)]
    ctrl = SoftPriorityController(robot, tasks[:n_tasks], objectives, constraints, tuner or QPTuner(), dt)
    scene = Scene(targets, obstacles)
    ctrl.bind(scene)
    return ctrl, scene, rng


def closed_loop_states(
    controller: Controller, scene: Scene, q0: np.ndarray, n: int, dt: float = 0.01
) -> tuple[list[tuple[np.ndarray, np.ndarray]], float]:
    """(q, q̇) of n ticks of the controller in closed loop on a kinematic plant from rest at
    q0, with the fraction of ticks that needed the relaxed QP."""
    from softprio.sim import KinematicPlant

    plant = KinematicPlant(q0, np.zeros(q0.size), dt, "acceleration")
    states, relaxed = [], 0
    for _ in range(n):
        states.append((plant.q.copy(), plant.v.copy()))
        out = controller.tick(plant.q, plant.v, scene)
        relaxed += out.result.status != "optimal"
        plant.step(out.command)
    return states, relaxed / max(n, 1)


def start_configuration(ctrl: SoftPriorityController) -> np.ndarray:
    """The middle of the joint ranges (clipped to ±3 rad), where make_controller's scene is built."""
    lim = ctrl.robot.limits
    return 0.5 * (np.maximum(lim.q_min, -3.0) + np.minimum(lim.q_max, 3.0))
