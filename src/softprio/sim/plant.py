"""Kinematic plant: the robot as a double integrator."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from numba import njit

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
        if self._curved:
            dt = self.dt
            if self.level == "acceleration":
                dq = self.v * dt + 0.5 * command * dt * dt
                self.v += command * dt
            else:
                dq = command * dt
                self.v = np.array(command, dtype=float)
            self.q[:] = self._robot.integrate(self.q, dq)  # type: ignore[union-attr]
            return
        command = np.asarray(command, dtype=float)
        if command.shape != self.v.shape:
            raise ValueError(f"command has shape {command.shape}; the plant needs {self.v.shape}")
        _step(self.q, self.v, command, self.dt, self.level == "acceleration")


@njit(cache=True)
def _step(q, v, command, dt, acceleration):  # pragma: no cover - compiled
    """In place, element by element in the order of the NumPy expressions in :meth:`KinematicPlant.step`
    (q += v Δt + ½ q̈ Δt², v += q̈ Δt; or q += u Δt, v = u): the same values."""
    for i in range(q.size):
        if acceleration:
            q[i] += v[i] * dt + 0.5 * command[i] * dt * dt
            v[i] += command[i] * dt
        else:
            q[i] += command[i] * dt
            v[i] = command[i]
