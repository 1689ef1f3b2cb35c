"""Full 3-D orientation task."""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from softprio.robot import Robot
from softprio.scene import Scene
from softprio.tasks.base import DEFAULT_DAMPING, Task, TaskTerms


class OrientationTask(Task):
    """e = log₃(R R*ᵀ) [rad]: the world-frame rotation vector from R* to R.

    With Ṙ = [ω]× R, ė = Jlog₃(R R*ᵀ) (R R*ᵀ)ᵀ ω, so J = Jlog₃ R_eᵀ J_ω. The drift is
    J_e (J̇_ω q̇); the term J̇_e ω is left out: it vanishes at R = R* (it is then
    proportional to ω × ω) and is second order in (error × velocity) elsewhere.
    """

    _rotations = ("target_rotation",)

    def __init__(
        self,
        name: str,
        frame: str,
        rotation: np.ndarray,
        kp: float,
        kd: float,
        damping: float = DEFAULT_DAMPING,
    ) -> None:
        super().__init__(name, kp, kd, damping)
        self.frame = frame
        self.target_rotation = rotation  # checked as a rotation on every assignment (_rotations)

    def bind(self, robot: Robot, scene: Scene) -> None:
        self._k = robot.track(self.frame)

    def terms(self, robot: Robot, scene: Scene) -> TaskTerms:
        return orientation_terms(robot, self._k, self.target_rotation)


def orientation_terms(robot: Robot, k: int, target_rotation: np.ndarray) -> TaskTerms:
    """The terms of :class:`OrientationTask` for tracked frame ``k`` and target rotation R*."""
    r_err = robot.rotation[k] @ target_rotation.T
    j_e = pin.Jlog3(r_err) @ r_err.T
    jac = j_e @ robot.jacobian[k, 3:]
    return TaskTerms(pin.log3(r_err), jac, j_e @ robot.drift[k, 3:], np.zeros(3))
