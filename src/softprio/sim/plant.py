"""Kinematic plant: the robot as a double integrator."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from softprio.robot import Robot


class KinematicPlant:
    """Joint state (q, q̇ [rad/s]) integrated exactly over each control period Δt.

    ``acceleration`` commands are held constant over Δt: q ← q ⊕ (q̇Δt + ½q̈Δt²), q̇ ← q̇ + q̈Δt.
    ``velocity`` commands are tracked perfectly: q ← q ⊕ uΔt, q̇ ← u.

    q is the configuration (nq; [rad] or [m]). With ``robot`` given, ⊕ is its
    :meth:`~softprio.robot.Robot.integrate` (continuous joints stay on their unit circle) and
    the sizes are checked against it; without, q has nv entries and ⊕ is +.
    """

    def __init__(self, q0: np.ndarray, v0: np.ndarray, dt: float, level: str, robot: Robot | None = None) -> None:
        if level not in ("acceleration", "velocity"):
            raise ValueError(f"plant level must be 'acceleration' or 'velocity', got {level!r}")
        self.q = np.array(q0, dtype=float)
        self.v = np.array(v0, dtype=float)
        nq = self.v.size if robot is None else robot.nq
        if self.q.shape != (nq,) or (robot is not None and self.v.shape != (robot.nv,)):
            raise ValueError(f"q0 has {self.q.size} entries and v0 {self.v.size}; the robot needs {nq} and "
                             f"{self.v.size if robot is None else robot.nv}")  # fmt: skip
        self.dt = float(dt)
        self.level = level
        self._curved = robot is not None and robot.nq != robot.nv
        self._robot = robot

    def measure(self) -> tuple[np.ndarray, np.ndarray]:
        """The joint state the controller sees (exact: this plant has no sensor noise)."""
        return self.q.copy(), self.v.copy()

    def step(self, command: np.ndarray) -> None:
        """Advance the state by one control period under ``command``."""
        dt = self.dt
        if self.level == "acceleration":
            dq = self.v * dt + 0.5 * command * dt * dt
            self.v += command * dt
        else:
            dq = command * dt
            self.v = np.array(command, dtype=float)
        if self._curved:
            self.q[:] = self._robot.integrate(self.q, dq)  # type: ignore[union-attr]
        else:
            self.q += dq
