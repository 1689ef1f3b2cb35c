"""How squarely a camera axis looks at a target."""

from __future__ import annotations

import numpy as np
from numba import njit

from softprio.encoding import CompiledForm, Slots
from softprio.errors import UnknownFrameError
from softprio.linalg import cross
from softprio.objectives.base import Evaluation, GlobalFunction
from softprio.robot import Robot
from softprio.scene import Scene
from softprio.tasks.axis_alignment import axis_index
from softprio.tasks.gaze import MIN_SIGHT_DISTANCE


class GazeAlignment(GlobalFunction):
    """g = −aᵀu (dimensionless), a the frame's unit axis and u the unit line of sight from the
    frame origin to the target; minimum −1 when looking straight at it. As a constraint,
    g ≤ −cos θ keeps the target within a cone of half-angle θ about the axis.

    With ρ the distance and P = I − u uᵀ: ∂g/∂q = −(a × u)ᵀ J_ω + aᵀ (P/ρ) J_o and
    ∂g/∂t = −aᵀ (P/ρ) ṗ_t.
    """

    kind = "gaze_alignment"
    lowest = -1.0

    def __init__(self, frame: str, axis: str, target: str, name: str | None = None) -> None:
        self.frame = frame
        self.axis = axis_index(axis, "gaze_alignment")
        self.target = target
        self.name = name or f"gaze_{frame}_{target}"

    def bind(self, robot: Robot, scene: Scene) -> None:
        self._k = robot.track(self.frame)
        if self.target not in scene.targets:
            raise UnknownFrameError(f"{self.name}: the world has no target {self.target!r}")

    def _sight(self, robot: Robot, scene: Scene) -> tuple[np.ndarray, np.ndarray, float, np.ndarray]:
        a = robot.rotation[self._k, :, self.axis]
        p_t, v_t = scene.targets[self.target]
        r = p_t - robot.position[self._k]
        rho = max(float(np.linalg.norm(r)), MIN_SIGHT_DISTANCE)
        return a, r / rho, rho, v_t

    def evaluate(self, robot: Robot, scene: Scene) -> Evaluation:
        a, u, rho, v_t = self._sight(robot, scene)
        a_perp = (a - (a @ u) * u) / rho  # (P/ρ) a, P symmetric
        jac = robot.jacobian[self._k]
        grad = -cross(a, u) @ jac[3:] + a_perp @ jac[:3]
        return Evaluation(-float(a @ u), grad, -float(a_perp @ v_t))

    def error(self, robot: Robot, scene: Scene) -> float:
        a, u, _, _ = self._sight(robot, scene)
        return 1.0 - float(a @ u)

    def compiled_form(self, slots: Slots) -> CompiledForm:
        return CompiledForm(KIND, slots.frame(self.frame), slots.target(self.target), self.axis)


#: The kernel's dispatch code of :class:`GazeAlignment`.
KIND = 4


@njit(cache=True)
def value(q, v, pos, rot, jac, vel, tgt, obs, ints, par, grad):
    """The compiled :class:`GazeAlignment`: g = −aᵀu."""
    nv, k, obj = grad.size, ints[1], ints[2]
    ax = rot[k, :, ints[3]]
    r = tgt[obj, :3] - pos[k]
    rho = max(np.sqrt(r[0] * r[0] + r[1] * r[1] + r[2] * r[2]), 1e-6)
    u = r / rho
    au = ax[0] * u[0] + ax[1] * u[1] + ax[2] * u[2]
    perp = (ax - au * u) / rho
    cx = ax[1] * u[2] - ax[2] * u[1]
    cy = ax[2] * u[0] - ax[0] * u[2]
    cz = ax[0] * u[1] - ax[1] * u[0]
    for c in range(nv):
        grad[c] = -(cx * jac[k, 3, c] + cy * jac[k, 4, c] + cz * jac[k, 5, c]) + (
            perp[0] * jac[k, 0, c] + perp[1] * jac[k, 1, c] + perp[2] * jac[k, 2, c]
        )
    rate = -(perp[0] * tgt[obj, 3] + perp[1] * tgt[obj, 4] + perp[2] * tgt[obj, 5])
    return -au, rate, 1.0 - au
