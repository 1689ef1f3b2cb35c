"""Joint damping task: lets the weighted mixture brake."""

from __future__ import annotations

import numpy as np
from numba import njit

from softprio.encoding import CompiledForm, Slots
from softprio.robot import Robot
from softprio.scene import Scene
from softprio.tasks.base import Task, TaskTerms


class JointDampingTask(Task):
    """q̈ = −k_d q̇ [rad/s²]: e ≡ 0, J = I.

    With α ∈ [0, 1] the other columns can only be scaled down, not reversed, so without this
    column an acceleration-level mixture cannot decelerate a fast joint. At velocity level
    the column is zero (lowering the other weights already stops the robot).

    It keeps its own column under hierarchy columns (``in_hierarchy = False``): last in a
    hierarchy it would get only the null space the other tasks leave, none on a 6-joint arm
    with a position, an axis and a posture task, and the weights would have no column left to
    brake with (the weight QP then needed escape corrections on hundreds of ticks per episode
    on the Talos and Panda campaigns).
    """

    in_hierarchy = False

    def __init__(self, name: str, kd: float) -> None:
        super().__init__(name, 0.0, kd, 0.0)

    def terms(self, robot: Robot, scene: Scene) -> TaskTerms:
        zero = np.zeros(robot.nv)
        return TaskTerms(zero, np.eye(robot.nv), zero, zero)

    def acceleration(self, robot: Robot, scene: Scene) -> np.ndarray:
        return -self.kd * robot.v

    def velocity(self, robot: Robot, scene: Scene) -> np.ndarray:
        return np.zeros(robot.nv)

    def compiled_form(self, slots: Slots) -> CompiledForm:
        return CompiledForm(KIND)


#: The kernel's dispatch code of :class:`JointDampingTask`.
KIND = 4


@njit(cache=True)
def rows(level, q, v, pos, rot, jac, vel, drift, tgt, obs, ints, par, jm, rhs, col):
    """The column of :class:`JointDampingTask` itself (J⁺ = I): −k_d q̇, or 0 at velocity level."""
    kd = par[1]
    for c in range(v.size):
        col[c] = -kd * v[c] if level == 0 else 0.0
    return 0
