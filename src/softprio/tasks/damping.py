"""Joint damping task: lets the weighted mixture brake."""

from __future__ import annotations

import numpy as np

from softprio.robot import Robot
from softprio.scene import Scene
from softprio.tasks.base import Task, TaskTerms


class JointDampingTask(Task):
    """q̈ = −k_d q̇ [rad/s²]: e ≡ 0, J = I.

    With α ∈ [0, 1] the other columns can only be scaled down, not reversed, so without this
    column an acceleration-level mixture cannot decelerate a fast joint. At velocity level
    the column is zero (lowering the other weights already stops the robot).
    """

    def __init__(self, name: str, kd: float) -> None:
        super().__init__(name, 0.0, kd, 0.0)

    def terms(self, robot: Robot, scene: Scene) -> TaskTerms:
        zero = np.zeros(robot.nv)
        return TaskTerms(zero, np.eye(robot.nv), zero, zero)

    def acceleration(self, robot: Robot, scene: Scene) -> np.ndarray:
        return -self.kd * robot.v

    def velocity(self, robot: Robot, scene: Scene) -> np.ndarray:
        return np.zeros(robot.nv)
