"""Franka FR3 / Panda through ``franky`` (libfranka bundled), used by the host process.

franky runs libfranka's 1 kHz loop in C++ and takes motion updates from Python
asynchronously. softprio drives it at the velocity level: every command is a
``JointVelocityMotion`` whose target is held for ``duration`` and then ramped to rest by
franky's own jerk-limited generator (Ruckig, within the robot's velocity, acceleration and
jerk limits). So a command that is not renewed brakes the arm without any help from Python:
the first of the three layers that stop it (then the host's watchdog, then libfranka's and the
robot's own stop when the connection goes).

The same driver talks to a real robot and to ``franky-sim`` (a MuJoCo FR3 behind the libfranka
protocol on localhost): only the address differs.
"""

from __future__ import annotations

import numpy as np

from softprio.errors import ConnectionLostError, RobotFaultError, SoftprioError

#: FR3 joint limits from the robot's datasheet as franky reports them (joint_velocity_limit,
#: joint_acceleration_limit): [rad/s], [rad/s²].
FR3_V_MAX = np.array([2.175, 2.175, 2.175, 2.175, 2.61, 2.61, 2.61])
FR3_A_MAX = np.array([15.0, 7.5, 10.0, 12.5, 15.0, 20.0, 20.0])


def realtime_kernel() -> bool:
    """Whether this kernel is PREEMPT_RT (libfranka refuses to connect otherwise unless told)."""
    try:
        with open("/sys/kernel/realtime") as f:
            return f.read().strip() == "1"
    except OSError:
        return False


class FrankaDriver:
    """Franka FR3 (7 joints) at ``host`` through franky.

    Args:
        host: the robot's FCI address (franky-sim: the loopback address it prints, 127.0.0.1).
        realtime: ``enforce`` (libfranka refuses to run without a real-time kernel), ``ignore``,
            or ``auto``: enforce on a PREEMPT_RT kernel, ignore otherwise (the choice is in
            :attr:`notes`).
        dynamics_factor: franky's relative dynamics factor (0, 1] for the velocity generator
            (1 = the robot's full limits; softprio's own limits act before it).
    """

    dof = 7
    levels = ("velocity",)
    period = 0.001

    def __init__(self, host: str, realtime: str = "auto", dynamics_factor: float = 1.0) -> None:
        if realtime not in ("auto", "enforce", "ignore"):
            raise ValueError(f"realtime must be auto, enforce or ignore, got {realtime!r}")
        if not 0.0 < dynamics_factor <= 1.0:
            raise ValueError(f"dynamics_factor must be in (0, 1], got {dynamics_factor}")
        self.host, self.realtime, self.dynamics_factor = host, realtime, float(dynamics_factor)
        self.v_max, self.a_max = FR3_V_MAX.copy(), FR3_A_MAX.copy()
        self.notes: list[str] = []
        self._robot = None
        self._franky = None

    def connect(self) -> None:
        try:
            import franky
        except ImportError:
            raise SoftprioError("the Franka connection needs franky: pip install 'softprio[robot]'") from None
        self._franky = franky
        enforce = self.realtime == "enforce" or (self.realtime == "auto" and realtime_kernel())
        if not enforce:
            self.notes.append("libfranka real-time check ignored (no PREEMPT_RT kernel or realtime: ignore)")
        config = franky.RealtimeConfig.Enforce if enforce else franky.RealtimeConfig.Ignore
        try:
            self._robot = franky.Robot(self.host, realtime_config=config)
            self._robot.recover_from_errors()
            self._robot.relative_dynamics_factor = self.dynamics_factor
            self.v_max = np.array(self._robot.joint_velocity_limit.max, dtype=float)
            self.a_max = np.array(self._robot.joint_acceleration_limit.max, dtype=float)
        except Exception as exc:  # franky's NetworkException, RealtimeException, ...
            raise ConnectionLostError(f"franka:{self.host}: {exc}") from None

    def _call(self, what: str, fn, *args):
        if self._robot is None:
            raise ConnectionLostError(f"franka:{self.host}: not connected")
        franky = self._franky
        try:
            return fn(*args)
        except franky.NetworkException as exc:
            raise ConnectionLostError(f"franka:{self.host}: {what}: {exc}") from None
        except (franky.ControlException, franky.CommandException) as exc:
            raise RobotFaultError(f"franka:{self.host}: {what}: {exc}") from None
        except RuntimeError as exc:  # libfranka's "Net Exception" when the robot's side is gone
            raise ConnectionLostError(f"franka:{self.host}: {what}: {exc}") from None

    def state(self) -> tuple[np.ndarray, np.ndarray, float]:
        s = self._call("reading the state", lambda: self._robot.state)
        return np.array(s.q, dtype=float), np.array(s.dq, dtype=float), float(s.time.to_sec())

    def _velocity(self, target: np.ndarray, duration: float) -> None:
        franky = self._franky
        ms = max(1, round(duration * 1000.0))
        motion = franky.JointVelocityMotion(target, duration=franky.Duration(ms))
        self._call("sending a velocity command", lambda: self._robot.move(motion, asynchronous=True))

    def command(self, level: str, values: np.ndarray, duration: float) -> None:
        if level != "velocity":
            raise ValueError(f"the Franka driver takes level velocity, got {level!r}")
        values = np.asarray(values, dtype=float)
        if values.shape != (7,) or not np.isfinite(values).all():
            raise ValueError(f"velocity command must be 7 finite values [rad/s], got {values!r}")
        self._velocity(values, duration)

    def brake(self) -> None:
        # A zero target held for a second: franky ramps to it within the robot's limits and
        # the arm then stays still while the motion lasts.
        self._velocity(np.zeros(7), 1.0)

    def move_to(self, q: np.ndarray, speed: float = 0.2) -> None:
        """A point-to-point joint motion to ``q`` [rad] at ``speed`` of the limits (blocking)."""
        franky = self._franky
        motion = franky.JointMotion(np.asarray(q, dtype=float), relative_dynamics_factor=float(speed))
        self._call("moving to the start", lambda: self._robot.move(motion))

    def stop(self) -> None:
        if self._robot is None:
            return
        self.brake()
        self._call("ending the motion", lambda: self._robot.join_motion(2.0))

    def close(self) -> None:
        self._robot = None
