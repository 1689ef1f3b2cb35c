"""Gaze task: point one axis of a frame (a camera's optical axis) at a moving target."""

from __future__ import annotations

import numpy as np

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
