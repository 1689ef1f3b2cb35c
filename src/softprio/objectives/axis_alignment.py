"""Alignment of a frame axis with a world direction (the paper's eq. 17)."""

from __future__ import annotations

import numpy as np
from numba import njit

from softprio.encoding import CompiledForm, Slots
from softprio.linalg import cross
from softprio.objectives.base import Evaluation, GlobalFunction
from softprio.robot import Robot
from softprio.scene import Scene
from softprio.tasks.axis_alignment import axis_index, unit


class AxisAlignment(GlobalFunction):
    """g = aᵀ n_d (dimensionless), a the frame's unit axis in world; minimum −1 at a = −n_d.

    ∂g/∂q = (a × n_d)ᵀ J_ω, which vanishes at the optimum like a squared error.
    """

    kind = "axis_alignment"
    lowest = -1.0

    def __init__(self, frame: str, axis: str, direction: np.ndarray | list[float], name: str | None = None) -> None:
        self.frame = frame
        self.axis = axis_index(axis, "axis_alignment")
        self.direction = unit(direction, "axis_alignment")
        self.name = name or f"alignment_{frame}_{axis}"

    def bind(self, robot: Robot, scene: Scene) -> None:
        self._k = robot.track(self.frame)

    def evaluate(self, robot: Robot, scene: Scene) -> Evaluation:
        a = robot.rotation[self._k, :, self.axis]
        grad = cross(a, self.direction) @ robot.jacobian[self._k, 3:]
        return Evaluation(float(a @ self.direction), grad, 0.0)

    def error(self, robot: Robot, scene: Scene) -> float:
        return 1.0 + float(robot.rotation[self._k, :, self.axis] @ self.direction)

    def compiled_form(self, slots: Slots) -> CompiledForm:
        return CompiledForm(KIND, slots.frame(self.frame), 0, self.axis, tuple(self.direction))


#: The kernel's dispatch code of :class:`AxisAlignment`.
KIND = 1


@njit(cache=True)
def value(q, v, pos, rot, jac, vel, tgt, obs, ints, par, grad):
    """The compiled :class:`AxisAlignment`: g = aᵀn; par = n (3)."""
    nv, k = grad.size, ints[1]
    ax = rot[k, :, ints[3]]
    cx = ax[1] * par[2] - ax[2] * par[1]
    cy = ax[2] * par[0] - ax[0] * par[2]
    cz = ax[0] * par[1] - ax[1] * par[0]
    for c in range(nv):
        grad[c] = cx * jac[k, 3, c] + cy * jac[k, 4, c] + cz * jac[k, 5, c]
    g = ax[0] * par[0] + ax[1] * par[1] + ax[2] * par[2]
    return g, 0.0, 1.0 + g
