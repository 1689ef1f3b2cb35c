"""A robot driver used from the control process itself (no host process in between)."""

from __future__ import annotations

import time

import numpy as np

from softprio.connection.base import JointState, RobotConnection


class DirectConnection(RobotConnection):
    """The loop calls the driver (:class:`~softprio.connection.franka.FrankaDriver`,
    :class:`~softprio.connection.ur.URDriver`) directly: no inter-process round trip, but no
    watchdog apart from the controller either. What stops the robot when this process stalls
    or dies is the driver's dead-man (each command held for its expiry only, then a brake by
    the robot's own generator) and the robot's protocol (libfranka: the connection's packets
    stop; UR: the RTDE watchdog)."""

    def __init__(self, driver, name: str) -> None:
        self.driver, self.name = driver, name
        driver.connect()
        self.dof, self.levels, self.period = driver.dof, tuple(driver.levels), float(driver.period)
        self.v_max, self.a_max = np.asarray(driver.v_max, dtype=float), np.asarray(driver.a_max, dtype=float)
        self.notes = list(getattr(driver, "notes", []))
        self._closed = False

    def read(self) -> JointState:
        q, v, t = self.driver.state()
        return JointState(q, v, t, time.monotonic())

    def send(self, level: str, command: np.ndarray, expiry: float) -> None:
        self.driver.command(level, command, expiry - time.monotonic())

    def hold(self) -> None:
        self.driver.brake()

    def move_to(self, q: np.ndarray) -> JointState:
        """Move to joint positions ``q`` [rad] point to point (blocking; the path is not checked)."""
        self.driver.move_to(np.asarray(q, dtype=float))
        return self.read()

    def close(self) -> None:
        if not self._closed:
            self._closed = True
            try:
                self.driver.stop()
            finally:
                self.driver.close()
