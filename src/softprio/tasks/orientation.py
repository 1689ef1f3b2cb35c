"""Full 3-D orientation task."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
from numba import njit

from softprio import so3
from softprio.encoding import CompiledForm, Slots
from softprio.robot import Robot
from softprio.scene import Scene
from softprio.tasks.base import DEFAULT_DAMPING, Task, TaskTerms


class OrientationTask(Task):
    """e = log₃(R R*ᵀ) [rad]: the world-frame rotation vector from R* to R.

    With Ṙ = [ω]× R, ė = Jlog₃(R R*ᵀ) (R R*ᵀ)ᵀ ω, so J = Jlog₃ R_eᵀ J_ω. The drift is
    J_e (J̇_ω q̇); the term J̇_e ω is left out: it vanishes at R = R* (it is then
    proportional to ω × ω) and is second order in (error × velocity) elsewhere.
    """

    slides = True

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

    def compiled_form(self, slots: Slots) -> CompiledForm:
        return CompiledForm(KIND, slots.frame(self.frame), floats=self.target_rotation.ravel())


def orientation_terms(robot: Robot, k: int, target_rotation: np.ndarray) -> TaskTerms:
    """The terms of :class:`OrientationTask` for tracked frame ``k`` and target rotation R*."""
    r_err = robot.rotation[k] @ target_rotation.T
    j_e = pin.Jlog3(r_err) @ r_err.T
    jac = j_e @ robot.jacobian[k, 3:]
    return TaskTerms(pin.log3(r_err), jac, j_e @ robot.drift[k, 3:], np.zeros(3))


#: The kernel's dispatch code of :class:`OrientationTask`.
KIND = 6


@njit(cache=True)
def orientation_rows(level, kd, kp, R, target, jac, drift, v, jm, rhs):
    """J (into jm) and the law's right-hand side of :class:`OrientationTask`: e = log₃(R R*ᵀ),
    J = Jlog₃ R_eᵀ J_ω, drift Jlog₃ R_eᵀ (J̇_ω q̇)."""
    nv = v.size
    Rd = target.reshape((3, 3))
    Re = R @ Rd.T
    e = np.zeros(3)
    theta = so3.log3(Re, e)
    jl = np.zeros((3, 3))
    so3.jlog3(theta, e, jl)
    je = jl @ Re.T
    for a in range(3):
        for c in range(nv):
            jm[a, c] = je[a, 0] * jac[3, c] + je[a, 1] * jac[4, c] + je[a, 2] * jac[5, c]
    d = je @ drift[3:]
    for a in range(3):
        if level == 0:
            jv = 0.0
            for c in range(nv):
                jv += jm[a, c] * v[c]
            rhs[a] = d[a] + kd * jv + kp * e[a]
        else:
            rhs[a] = kp * e[a]


@njit(cache=True)
def rows(level, q, v, pos, rot, jac, vel, drift, tgt, obs, ints, par, jm, rhs, col):
    """The compiled rows of :class:`OrientationTask`: par = (head, R* (9, row-major))."""
    k = ints[1]
    orientation_rows(level, par[1], par[0], rot[k], par[5:14], jac[k], drift[k], v, jm, rhs)
    return 3
