"""Kinematic plant: the robot as a double integrator."""

from __future__ import annotations

import numpy as np


class KinematicPlant:
    """Joint state (q [rad], q̇ [rad/s]) integrated exactly over each control period Δt.

    ``acceleration`` commands are held constant over Δt: q ← q + q̇Δt + ½q̈Δt², q̇ ← q̇ + q̈Δt.
    ``velocity`` commands are tracked perfectly: q ← q + uΔt, q̇ ← u.
    """

    def __init__(self, q0: np.ndarray, v0: np.ndarray, dt: float, level: str) -> None:
        if level not in ("acceleration", "velocity"):
            raise ValueError(f"plant level must be 'acceleration' or 'velocity', got {level!r}")
        self.q = np.array(q0, dtype=float)
        self.v = np.array(v0, dtype=float)
        if self.q.shape != self.v.shape:
            raise ValueError(f"q0 has {self.q.size} entries but v0 has {self.v.size}")
        self.dt = float(dt)
        self.level = level

    def measure(self) -> tuple[np.ndarray, np.ndarray]:
        """The joint state the controller sees (exact: this plant has no sensor noise)."""
        return self.q.copy(), self.v.copy()

    def step(self, command: np.ndarray) -> None:
        """Advance the state by one control period under ``command``."""
        dt = self.dt
        if self.level == "acceleration":
            self.q += self.v * dt + 0.5 * command * dt * dt
            self.v += command * dt
        else:
            self.q += command * dt
            self.v = np.array(command, dtype=float)
