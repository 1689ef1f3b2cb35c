"""Clearance of a frame (or joint origin) from a spherical obstacle (the paper's eq. 18, 22)."""

from __future__ import annotations

import numpy as np
from numba import njit

from softprio.encoding import CompiledForm, Slots
from softprio.errors import UnknownFrameError
from softprio.objectives.base import Evaluation, GlobalFunction
from softprio.robot import Robot
from softprio.scene import Scene


class Clearance(GlobalFunction):
    """g = −‖p − p_o‖ [m]; as a constraint g ≤ −d_safe keeps p outside the safety sphere.

    With n = (p − p_o)/‖p − p_o‖: ∂g/∂q = −nᵀ J_p and ∂g/∂t = nᵀ ṗ_o (from the measured
    obstacle velocity). The reported error is the distance itself [m].
    """

    kind = "clearance"

    def __init__(self, frame: str, obstacle: str, name: str | None = None) -> None:
        self.frame = frame
        self.obstacle = obstacle
        self.name = name or f"clearance_{frame}_{obstacle}"

    def bind(self, robot: Robot, scene: Scene) -> None:
        self._k = robot.track(self.frame)
        if self.obstacle not in scene.obstacles:
            raise UnknownFrameError(f"{self.name}: the world has no obstacle {self.obstacle!r}")

    def evaluate(self, robot: Robot, scene: Scene) -> Evaluation:
        p_o, v_o = scene.obstacles[self.obstacle]
        diff = robot.position[self._k] - p_o
        d = float(np.linalg.norm(diff))
        n = diff / max(d, 1e-12)
        return Evaluation(-d, -(n @ robot.jacobian[self._k, :3]), float(n @ v_o))

    def values_from_positions(self, positions: np.ndarray, obstacles: dict[str, np.ndarray]) -> np.ndarray:
        return -np.linalg.norm(positions[:, self._k] - obstacles[self.obstacle], axis=1)

    def error(self, robot: Robot, scene: Scene) -> float:
        return float(np.linalg.norm(robot.position[self._k] - scene.obstacles[self.obstacle][0]))

    def compiled_form(self, slots: Slots) -> CompiledForm:
        return CompiledForm(KIND, slots.frame(self.frame), slots.obstacle(self.obstacle))


#: The kernel's dispatch code of :class:`Clearance`.
KIND = 2


@njit(cache=True)
def value(q, v, pos, rot, jac, vel, tgt, obs, ints, par, grad):
    """The compiled :class:`Clearance`: g = −d [m] (signature: :mod:`softprio.encoding`)."""
    nv, k, obj = grad.size, ints[1], ints[2]
    dx = pos[k, 0] - obs[obj, 0]
    dy = pos[k, 1] - obs[obj, 1]
    dz = pos[k, 2] - obs[obj, 2]
    d = np.sqrt(dx * dx + dy * dy + dz * dz)
    s = 1.0 / max(d, 1e-12)
    gx, gy, gz = -dx * s, -dy * s, -dz * s
    rate = -(gx * obs[obj, 3] + gy * obs[obj, 4] + gz * obs[obj, 5])
    for c in range(nv):
        grad[c] = gx * jac[k, 0, c] + gy * jac[k, 1, c] + gz * jac[k, 2, c]
    return -d, rate, d
