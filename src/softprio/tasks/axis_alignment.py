"""Axis alignment task: point one axis of a frame along a world direction."""

from __future__ import annotations

import numpy as np
from numba import njit

from softprio import so3
from softprio.encoding import CompiledForm, Slots
from softprio.linalg import cross, skew
from softprio.robot import Robot
from softprio.scene import Scene
from softprio.tasks.base import DEFAULT_DAMPING, Task, TaskTerms

AXES = {"x": 0, "y": 1, "z": 2}


def unit(direction: np.ndarray | list[float], what: str) -> np.ndarray:
    """The direction normalised; a clear error for a zero or non-finite vector."""
    d = np.asarray(direction, dtype=float).reshape(3)
    n = np.linalg.norm(d)
    if not np.isfinite(n) or n < 1e-9:
        raise ValueError(f"{what}: direction must be a finite non-zero 3-vector, got {d}")
    return d / n


def axis_index(axis: str, what: str) -> int:
    """Column of the rotation matrix for an axis name ``x``, ``y`` or ``z``."""
    if axis not in AXES:
        raise ValueError(f"{what}: axis must be one of x, y, z, got {axis!r}")
    return AXES[axis]


class AxisAlignmentTask(Task):
    """e = a − a* with a the frame's unit ``axis`` in world and a* a unit world direction.

    ȧ = ω × a, so J = −[a]× J_ω (rank 2: rotations about a do not move it) and the drift
    is −[a]× (J̇_ω q̇) + ω × (ω × a).
    """

    slides = True

    def __init__(
        self,
        name: str,
        frame: str,
        axis: str,
        direction: np.ndarray | list[float],
        kp: float,
        kd: float,
        damping: float = DEFAULT_DAMPING,
    ) -> None:
        super().__init__(name, kp, kd, damping)
        self.frame = frame
        self.axis = axis_index(axis, f"task {name!r}")
        self.direction = unit(direction, f"task {name!r}")

    def bind(self, robot: Robot, scene: Scene) -> None:
        self._k = robot.track(self.frame)

    def terms(self, robot: Robot, scene: Scene) -> TaskTerms:
        k = self._k
        a = robot.rotation[k, :, self.axis]
        w = robot.velocity[k, 3:]
        jac = -skew(a) @ robot.jacobian[k, 3:]
        drift = -cross(a, robot.drift[k, 3:]) + cross(w, cross(w, a))
        return TaskTerms(a - self.direction, jac, drift, np.zeros(3))

    def compiled_form(self, slots: Slots) -> CompiledForm:
        return CompiledForm(KIND, slots.frame(self.frame), 0, self.axis, tuple(self.direction))


#: The kernel's dispatch code of :class:`AxisAlignmentTask`.
KIND = 1


@njit(cache=True)
def rows(level, q, v, pos, rot, jac, vel, drift, tgt, obs, ints, par, jm, rhs, col):
    """The compiled rows of :class:`AxisAlignmentTask`: par = (head, a* (3))."""
    kp, kd, k = par[0], par[1], ints[1]
    nv = v.size
    tmp, tmp2 = np.zeros(3), np.zeros(3)
    ax = rot[k, :, ints[3]]
    for c in range(nv):
        so3.cross(ax, jac[k, 3:, c], tmp)
        for a in range(3):
            jm[a, c] = -tmp[a]
    w = vel[k, 3:]
    so3.cross(w, ax, tmp)
    so3.cross(w, tmp, tmp2)  # ω × (ω × a)
    so3.cross(ax, drift[k, 3:], tmp)
    for a in range(3):
        e = ax[a] - par[5 + a]
        if level == 0:
            jv = 0.0
            for c in range(nv):
                jv += jm[a, c] * v[c]
            rhs[a] = (-tmp[a] + tmp2[a]) + kd * jv + kp * e
        else:
            rhs[a] = kp * e
    return 3
