"""Gaze task: point one axis of a frame (a camera's optical axis) at a moving target."""

from __future__ import annotations

import numpy as np
from numba import njit

from softprio import so3
from softprio.encoding import CompiledForm, Slots
from softprio.linalg import cross, skew
from softprio.robot import Robot
from softprio.scene import Scene
from softprio.tasks.axis_alignment import axis_index
from softprio.tasks.base import DEFAULT_DAMPING, Task, TaskTerms

#: Below this camera-target distance [m] the line of sight is undefined; it is clamped.
MIN_SIGHT_DISTANCE = 1e-6


class GazeTask(Task):
    """e = a − u with a the frame's unit ``axis`` in world and u = r/ρ the unit line of sight
    from the frame origin o to the target p_t (r = p_t − o, ρ = ‖r‖).

    With P = I − u uᵀ (u̇ = P ṙ/ρ): J = −[a]× J_ω + (P/ρ) J_o, ∂e/∂t = −(P/ρ) ṗ_t, and the
    drift is that of the axis, −[a]× (J̇_ω q̇) + ω × (ω × a), plus that of the line of sight,
    (P/ρ) (J̇_o q̇) + (2 u̇ ρ̇ + u (u̇ᵀ ṙ))/ρ with ρ̇ = uᵀ ṙ (target acceleration taken as 0).
    """

    slides = True

    def __init__(
        self,
        name: str,
        frame: str,
        axis: str,
        target: str,
        kp: float,
        kd: float,
        damping: float = DEFAULT_DAMPING,
    ) -> None:
        super().__init__(name, kp, kd, damping)
        self.frame = frame
        self.axis = axis_index(axis, f"task {name!r}")
        self.target = target

    def bind(self, robot: Robot, scene: Scene) -> None:
        self._bind_frame_and_target(robot, scene, self.frame, self.target)

    def terms(self, robot: Robot, scene: Scene) -> TaskTerms:
        k = self._k
        a = robot.rotation[k, :, self.axis]
        w, v_o = robot.velocity[k, 3:], robot.velocity[k, :3]
        p_t, v_t = scene.targets[self.target]
        r = p_t - robot.position[k]
        rho = max(float(np.linalg.norm(r)), MIN_SIGHT_DISTANCE)
        u = r / rho
        p_rho = (np.eye(3) - np.outer(u, u)) / rho
        jac = -skew(a) @ robot.jacobian[k, 3:] + p_rho @ robot.jacobian[k, :3]
        r_dot = v_t - v_o
        rho_dot = float(u @ r_dot)
        u_dot = p_rho @ r_dot
        drift = (
            -cross(a, robot.drift[k, 3:]) + cross(w, cross(w, a))
            + p_rho @ robot.drift[k, :3] + (2.0 * rho_dot * u_dot + float(u_dot @ r_dot) * u) / rho
        )  # fmt: skip
        return TaskTerms(a - u, jac, drift, -p_rho @ v_t)

    def compiled_form(self, slots: Slots) -> CompiledForm:
        return CompiledForm(KIND, slots.frame(self.frame), slots.target(self.target), self.axis)


#: The kernel's dispatch code of :class:`GazeTask`.
KIND = 5


@njit(cache=True)
def gaze_rows(level, kd, kp, ax, p, jac, vel, drift, tgt, v, jm, rhs):
    """J (into jm) and the law's right-hand side (into rhs) of :class:`GazeTask`."""
    nv = v.size
    r = tgt[:3] - p
    rho = max(np.sqrt(r[0] * r[0] + r[1] * r[1] + r[2] * r[2]), 1e-6)
    u = r / rho
    pr = np.zeros((3, 3))
    for a in range(3):
        for b in range(3):
            pr[a, b] = ((1.0 if a == b else 0.0) - u[a] * u[b]) / rho
    tmp = np.zeros(3)
    for c in range(nv):
        so3.cross(ax, jac[3:, c], tmp)
        for a in range(3):
            jm[a, c] = -tmp[a] + pr[a, 0] * jac[0, c] + pr[a, 1] * jac[1, c] + pr[a, 2] * jac[2, c]
    r_dot = tgt[3:] - vel[:3]
    u_dot = pr @ r_dot
    rho_dot = u[0] * r_dot[0] + u[1] * r_dot[1] + u[2] * r_dot[2]
    udr = u_dot[0] * r_dot[0] + u_dot[1] * r_dot[1] + u_dot[2] * r_dot[2]
    w = vel[3:]
    wa, wwa, a_dw = np.zeros(3), np.zeros(3), np.zeros(3)
    so3.cross(w, ax, wa)
    so3.cross(w, wa, wwa)
    so3.cross(ax, drift[3:], a_dw)
    los_drift = pr @ drift[:3]
    de_dt = -(pr @ tgt[3:])
    for a in range(3):
        e = ax[a] - u[a]
        if level == 0:
            jv = 0.0
            for c in range(nv):
                jv += jm[a, c] * v[c]
            d = -a_dw[a] + wwa[a] + los_drift[a] + (2.0 * rho_dot * u_dot[a] + udr * u[a]) / rho
            rhs[a] = d + kd * (jv + de_dt[a]) + kp * e
        else:
            rhs[a] = kp * e + de_dt[a]


@njit(cache=True)
def rows(level, q, v, pos, rot, jac, vel, drift, tgt, obs, ints, par, jm, rhs, col):
    """The compiled rows of :class:`GazeTask`."""
    k = ints[1]
    gaze_rows(level, par[1], par[0], rot[k, :, ints[3]], pos[k], jac[k], vel[k], drift[k], tgt[ints[2]], v, jm, rhs)
    return 3
