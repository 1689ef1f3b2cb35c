"""The robot connection: one small interface between the real-time loop and a robot.

A connection reads the robot's measured joint state with its timestamp and sends one command
per control period at a level the robot accepts. Three families implement it:

- :class:`~softprio.connection.plant.PlantConnection`: softprio's own plants (kinematic,
  MuJoCo), stepped once per command; the loop's deadlines and faults can be exercised without
  hardware;
- :class:`~softprio.connection.hosted.HostedConnection`: a robot whose driver lives in a
  separate *host* process (:mod:`softprio.connection.host`) with a watchdog that brakes the
  robot when the controller stops sending (a stalled tick, a crash, SIGKILL). The drivers are
  :class:`~softprio.connection.franka.FrankaDriver` (libfranka through ``franky``) and
  :class:`~softprio.connection.ur.URDriver` (Universal Robots through ``ur_rtde``).

Units: joint positions [rad], velocities [rad/s], accelerations [rad/s²], torques [N·m];
times [s] on the host's monotonic clock (``time.monotonic``) unless named robot time.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import Protocol

import numpy as np

#: Command levels a robot may accept.
LEVELS = ("acceleration", "velocity", "torque")


@dataclass(frozen=True)
class JointState:
    """A measured joint state.

    Attributes:
        q: joint positions (dof,) [rad] (angles, also of continuous joints: the loop turns them
            into the robot model's configuration).
        v: joint velocities (dof,) [rad/s].
        robot_time: the robot's own clock at the measurement [s] (Franka: time since the
            connection opened; a plant: its simulated time).
        received: host monotonic time at which the loop got it [s].
    """

    q: np.ndarray
    v: np.ndarray
    robot_time: float
    received: float


@dataclass(frozen=True)
class HostReport:
    """What the host process did on its own since the connection opened (counters)."""

    watchdog_brakes: int = 0  #: commands it sent itself because none came in time
    forwarded: int = 0  #: commands it forwarded to the robot
    stale_commands: int = 0  #: commands that arrived after their expiry and were dropped
    refused: int = 0  #: non-finite commands refused (the host braked instead)
    state: str = "running"  #: running, braking, holding, stopped, lost
    error: str = ""  #: the driver's last error message, if any


class RobotConnection(ABC):
    """The loop's view of a robot.

    Attributes:
        name: what it is and where (e.g. ``franka:127.0.0.1``).
        dof: number of joints it commands.
        levels: command levels it accepts, best first (subset of :data:`LEVELS`).
        period: the robot's own control period [s] (Franka 0.001, UR e-Series 0.002); the loop
            runs at a multiple of it.
        v_max, a_max: joint speed [rad/s] and acceleration [rad/s²] limits the robot enforces;
            the safe stop brakes within ``a_max``.
    """

    name: str
    dof: int
    levels: tuple[str, ...]
    period: float
    v_max: np.ndarray
    a_max: np.ndarray

    @abstractmethod
    def read(self) -> JointState:
        """The newest measured joint state; raises :class:`ConnectionLostError`."""

    @abstractmethod
    def send(self, level: str, command: np.ndarray, expiry: float) -> None:
        """Send one command at ``level`` (one of :attr:`levels`), valid until host time
        ``expiry`` [s]: a robot that gets nothing newer by then brakes to rest by itself.
        Raises :class:`ConnectionLostError`."""

    @abstractmethod
    def hold(self) -> None:
        """Keep the robot at rest where it is (zero joint speed), as long as the connection lives."""

    @abstractmethod
    def close(self) -> None:
        """End the motion (the robot holds where it is) and release the robot. Idempotent."""

    def report(self) -> HostReport:
        """What the robot side did on its own (a hosted connection's watchdog); default: nothing."""
        return HostReport()

    def __enter__(self) -> RobotConnection:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class Driver(Protocol):
    """A robot's own interface, driven by the host process (:mod:`softprio.connection.host`).

    A driver is used from one thread. Every method may raise :class:`ConnectionLostError` or
    :class:`RobotFaultError`."""

    dof: int
    levels: tuple[str, ...]
    period: float
    v_max: np.ndarray
    a_max: np.ndarray

    def connect(self) -> None:
        """Open the connection and make the robot ready to move (errors recovered)."""

    def state(self) -> tuple[np.ndarray, np.ndarray, float]:
        """(q [rad], q̇ [rad/s], robot time [s]): the newest measured state."""

    def command(self, level: str, values: np.ndarray, duration: float) -> None:
        """Command joint velocities [rad/s] (``velocity``) or a joint reference with torque
        feed-forward (``torque``), held for at most ``duration`` [s], after which the robot
        brakes to rest on its own where the robot's interface allows it."""

    def brake(self) -> None:
        """Bring the robot to rest within its acceleration limits (zero joint speed target)."""

    def stop(self) -> None:
        """End the motion; the robot holds where it is."""

    def close(self) -> None:
        """Release the robot (idempotent)."""


def parse_robot_address(spec: str) -> tuple[str, str]:
    """``franka:HOST`` or ``ur:HOST`` → (kind, host); raises ValueError naming what is wrong."""
    kind, sep, host = spec.partition(":")
    kinds = ("franka", "ur")
    if not sep or kind not in kinds or not host:
        raise ValueError(f"robot address {spec!r}: expected KIND:HOST with KIND one of {', '.join(kinds)}, "
                         "e.g. franka:127.0.0.1")  # fmt: skip
    return kind, host
