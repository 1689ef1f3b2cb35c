"""Posture task: pull selected joints to a reference configuration."""

from __future__ import annotations

import numpy as np
from numba import njit

from softprio.encoding import CompiledForm, Slots
from softprio.robot import Robot
from softprio.scene import Scene
from softprio.tasks.base import Task, TaskTerms


class PostureTask(Task):
    """e = S (q ⊖ q*) [rad] for the joints selected by ``mask`` (S a selection matrix).

    ``reference`` q* holds joint positions (nv, [rad] or [m]; see :meth:`Robot.configuration`);
    q ⊖ q* is q − q*, taken the short way round on continuous joints (:meth:`Robot.offset`).
    J = S, so J⁺ = Sᵀ exactly and no damping is needed: masked-out joints get zero.
    """

    def __init__(
        self,
        name: str,
        reference: np.ndarray,
        kp: float,
        kd: float,
        mask: np.ndarray | list[bool] | None = None,
    ) -> None:
        super().__init__(name, kp, kd, 0.0)
        self.reference = np.asarray(reference, dtype=float)
        if not np.isfinite(self.reference).all():
            raise ValueError(f"task {name!r}: the posture reference must be finite, got {self.reference}")
        sel = np.ones(self.reference.size) if mask is None else np.asarray(mask, dtype=float)
        if sel.shape != self.reference.shape:
            raise ValueError(f"task {name!r}: mask has {sel.size} entries, reference {self.reference.size}")
        self.mask = (sel != 0).astype(float)

    def bind(self, robot: Robot, scene: Scene) -> None:
        if self.reference.size != robot.nv:
            raise ValueError(f"task {self.name!r}: reference has {self.reference.size} joints, robot {robot.nv}")

    def terms(self, robot: Robot, scene: Scene) -> TaskTerms:
        rows = np.flatnonzero(self.mask)
        jac = np.eye(robot.nv)[rows]
        zero = np.zeros(rows.size)
        return TaskTerms(robot.offset(robot.q, self.reference)[rows], jac, zero, zero)

    def acceleration(self, robot: Robot, scene: Scene) -> np.ndarray:
        return -self.mask * (self.kd * robot.v + self.kp * robot.offset(robot.q, self.reference))

    def velocity(self, robot: Robot, scene: Scene) -> np.ndarray:
        return -self.mask * self.kp * robot.offset(robot.q, self.reference)

    def compiled_form(self, slots: Slots) -> CompiledForm:
        return CompiledForm(KIND, floats=np.concatenate([self.reference, self.mask]))


#: The kernel's dispatch code of :class:`PostureTask`.
KIND = 2


@njit(cache=True)
def rows(level, q, v, pos, rot, jac, vel, drift, tgt, obs, ints, par, jm, rhs, col):
    """The column of :class:`PostureTask` itself (J = S): par = (head, q* (nv), mask (nv));
    the controller keeps q* within π of q on continuous joints."""
    kp, kd = par[0], par[1]
    nv = v.size
    for c in range(nv):
        err = q[c] - par[5 + c]
        if level == 0:
            col[c] = -par[5 + nv + c] * (kd * v[c] + kp * err)
        else:
            col[c] = -par[5 + nv + c] * kp * err
    return 0
