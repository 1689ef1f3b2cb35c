"""Repulsion task: push a frame (or joint origin) away from an obstacle."""

from __future__ import annotations

import numpy as np
from numba import njit

from softprio.encoding import CompiledForm, Slots
from softprio.errors import UnknownFrameError
from softprio.robot import Robot
from softprio.scene import Scene
from softprio.tasks.base import DEFAULT_DAMPING, Task, TaskTerms


class RepulsionTask(Task):
    """One-sided distance task: e = min(d − d*, 0) [m], d = ‖p − p_o‖.

    Active only inside the activation distance d* (the column is zero outside, so the task
    never pulls towards the obstacle). With n = (p − p_o)/d and relative velocity
    u = ṗ − ṗ_o: J = nᵀ J_p, ∂e/∂t = −nᵀ ṗ_o, drift = nᵀ J̇_p q̇ + (‖u‖² − (nᵀu)²)/d
    (obstacle acceleration taken as zero). The paper's dynamic-obstacle task 3 is this task
    on the ``wrist_1_joint`` origin (joint 4).
    """

    def __init__(
        self,
        name: str,
        frame: str,
        obstacle: str,
        distance: float,
        kp: float,
        kd: float,
        damping: float = DEFAULT_DAMPING,
    ) -> None:
        super().__init__(name, kp, kd, damping)
        if not (np.isfinite(distance) and distance > 0):
            raise ValueError(f"task {name!r}: activation distance must be > 0 m")
        self.frame = frame
        self.obstacle = obstacle
        self.distance = float(distance)

    def bind(self, robot: Robot, scene: Scene) -> None:
        self._k = robot.track(self.frame)
        if self.obstacle not in scene.obstacles:
            raise UnknownFrameError(f"task {self.name!r}: the world has no obstacle {self.obstacle!r}")

    def _geometry(self, robot: Robot, scene: Scene) -> tuple[np.ndarray, float, np.ndarray]:
        p_o, v_o = scene.obstacles[self.obstacle]
        diff = robot.position[self._k] - p_o
        d = float(np.linalg.norm(diff))
        return diff / max(d, 1e-9), d, v_o

    def terms(self, robot: Robot, scene: Scene) -> TaskTerms:
        k = self._k
        n, d, v_o = self._geometry(robot, scene)
        jac = (n @ robot.jacobian[k, :3])[None, :]
        u = robot.velocity[k, :3] - v_o
        drift = n @ robot.drift[k, :3] + (u @ u - (n @ u) ** 2) / max(d, 1e-9)
        return TaskTerms(np.array([min(d - self.distance, 0.0)]), jac, np.array([drift]), np.array([-(n @ v_o)]))

    def compiled_form(self, slots: Slots) -> CompiledForm:
        return CompiledForm(KIND, slots.frame(self.frame), slots.obstacle(self.obstacle), floats=(self.distance,))

    def hierarchy_jacobian(self, robot: Robot, scene: Scene) -> np.ndarray | None:
        """None while the frame is farther than ``distance`` (the task's column is zero then:
        it takes no part in a hierarchy rather than holding the others still along the normal)."""
        return super().hierarchy_jacobian(robot, scene) if self._active(robot, scene) else None

    def _active(self, robot: Robot, scene: Scene) -> bool:
        return self._geometry(robot, scene)[1] < self.distance

    def acceleration(self, robot: Robot, scene: Scene) -> np.ndarray:
        if not self._active(robot, scene):
            return np.zeros(robot.nv)
        return super().acceleration(robot, scene)

    def velocity(self, robot: Robot, scene: Scene) -> np.ndarray:
        if not self._active(robot, scene):
            return np.zeros(robot.nv)
        return super().velocity(robot, scene)


#: The kernel's dispatch code of :class:`RepulsionTask`.
KIND = 3


@njit(cache=True)
def rows(level, q, v, pos, rot, jac, vel, drift, tgt, obs, ints, par, jm, rhs, col):
    """The compiled rows of :class:`RepulsionTask` (1 row while closer than the distance
    par[5] [m], else the zero column)."""
    kp, kd, k, obj = par[0], par[1], ints[1], ints[2]
    nv = v.size
    tmp = np.zeros(3)
    d2 = 0.0
    for a in range(3):
        tmp[a] = pos[k, a] - obs[obj, a]
        d2 += tmp[a] * tmp[a]
    d = np.sqrt(d2)
    if d >= par[5]:
        for c in range(nv):
            col[c] = 0.0
        return 0
    dd = max(d, 1e-9)
    for a in range(3):
        tmp[a] /= dd
    jn_v, n_drift, uu, nu, n_vo = 0.0, 0.0, 0.0, 0.0, 0.0
    for c in range(nv):
        s = 0.0
        for a in range(3):
            s += tmp[a] * jac[k, a, c]
        jm[0, c] = s
        jn_v += s * v[c]
    for a in range(3):
        u = vel[k, a] - obs[obj, 3 + a]
        n_drift += tmp[a] * drift[k, a]
        uu += u * u
        nu += tmp[a] * u
        n_vo += tmp[a] * obs[obj, 3 + a]
    e = min(d - par[5], 0.0)
    if level == 0:
        rhs[0] = (n_drift + (uu - nu * nu) / dd) + kd * (jn_v - n_vo) + kp * e
    else:
        rhs[0] = kp * e - n_vo
    return 1
