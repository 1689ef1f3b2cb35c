"""Universal Robots (UR5 / UR5e) through ``ur_rtde``, used by the host process.

ur_rtde talks RTDE to the controller: :class:`rtde_receive.RTDEReceiveInterface` reads the
measured state, :class:`rtde_control.RTDEControlInterface` uploads a URScript control program and
passes commands to it through RTDE input registers. softprio drives it at the velocity level with
``speedJ``: the program's speed thread keeps running ``speedj`` towards the newest target until
another command, ``speedStop`` or the end of the program.

Two things stop the arm when commands stop coming: the host's watchdog (it calls
:meth:`URDriver.brake`), then the controller's RTDE watchdog (``setWatchdog``), which acts even
when the host process or the network is gone: it ends the control program when no RTDE input
update arrived for ``WATCHDOG_PERIODS`` periods, and the controller brings the arm to rest itself.

Checked against ur_rtde 1.6.5's Python API (its pybind11 signatures; ``tests/test_connection_ur.py``)
and its control script; not run against a controller or URSim here.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from softprio.errors import ConnectionLostError, RobotFaultError, SoftprioError

#: Joint speed limit of every joint of the UR5 and the UR5e: 180 °/s = π [rad/s] (UR5 / UR5e
#: technical specifications, "joint ranges and speeds").
UR5_V_MAX = math.pi
#: Default joint acceleration limit [rad/s²]: the deceleration ur_rtde uses by default to end
#: speed mode (``speedStop(a=10.0)``, also ``servoStop``), a quarter of the 40 rad/s² ur_rtde
#: accepts in ``speedJ``/``moveJ`` (``UR_JOINT_ACCELERATION_MAX``), and softprio's own default
#: for the simulated UR5 (:data:`softprio.robot.DEFAULT_ACCELERATION_LIMIT`). ``speedJ``'s own
#: default (0.5 rad/s²) is an example value, not a limit: a safe stop from π rad/s at 0.5 rad/s²
#: would take 6.3 s over 9.9 rad.
UR5_A_MAX = 10.0
#: ur_rtde rejects a larger ``speedJ``/``moveJ`` acceleration (std::invalid_argument) [rad/s²].
RTDE_ACCELERATION_MAX = 40.0
#: ur_rtde rejects a larger ``moveJ`` speed (``UR_JOINT_VELOCITY_MAX``, π rounded down) [rad/s].
RTDE_SPEED_MAX = 3.14
#: Highest RTDE rate of each model [Hz]: e-Series 500 (a 2 ms period), CB3 125 (8 ms).
RTDE_RATE = {"ur5e": 500.0, "ur5": 125.0}
#: RTDE periods without an input update after which the controller's watchdog ends the program.
WATCHDOG_PERIODS = 10
#: Joint speed below which the arm counts as at rest [rad/s].
REST_SPEED = 0.005
#: How close ``move_to`` must end to its target [rad] (moveJ is position controlled).
MOVE_TOLERANCE = 1e-3
#: ``getRobotMode`` values (ur_rtde's docstring); 7 is the only one that moves.
ROBOT_MODES = {-1: "NO_CONTROLLER", 0: "DISCONNECTED", 1: "CONFIRM_SAFETY", 2: "BOOTING", 3: "POWER_OFF",
               4: "POWER_ON", 5: "IDLE", 6: "BACKDRIVE", 7: "RUNNING", 8: "UPDATING_FIRMWARE"}  # fmt: skip
ROBOT_MODE_RUNNING = 7


class URDriver:
    """A UR5 / UR5e (6 joints) at ``host`` through ur_rtde, at the velocity level.

    Velocity only: UR's torque control (ur_rtde's ``directTorque``) is a beta feature of recent
    PolyScope versions, so softprio's torque-level scenes are simulation-only on a UR (MuJoCo).

    Commands are ``speedJ(qd, a, period)``. ur_rtde's control program repeats
    ``speedj(target, a, t)`` in a loop and picks up the newest target between two calls, so
    ``t`` is how late a new target may take effect (one RTDE period, as in ur_rtde's own speedJ
    example), not an expiry: a command's ``duration`` cannot be handed to the robot. What expires
    a command on a UR is the controller's RTDE watchdog, set in :meth:`connect` to
    ``frequency / WATCHDOG_PERIODS`` [Hz]: it ends the control program :attr:`watchdog_trip`
    seconds (10 periods: 20 ms at 500 Hz, 80 ms on a CB3 at 125 Hz) after the last RTDE input
    update, and the controller then stops the arm itself. Every command and brake is such an
    update. When the program was ended that way while the host sent nothing (the host holding
    between runs), the next command or ``move_to`` uploads it again (counted in
    :attr:`restarts`); a program that ends while commands come in time (a stop on the pendant, a
    script error) is a :class:`RobotFaultError`, as are protective and emergency stops (never cleared
    here: clear them on the pendant).

    Args:
        host: the controller's address (e-Series: in remote control mode).
        frequency: RTDE rate [Hz]; e-Series up to 500 (period 2 ms), CB3 (``model="ur5"``) up to
            125 (8 ms).
        model: ``ur5e`` or ``ur5`` (CB3); both have the limits below.
        a_max: joint acceleration limit [rad/s²] for every joint (default :data:`UR5_A_MAX`),
            at most the 40 rad/s² ur_rtde accepts.

    Attributes:
        period: 1 / frequency [s].
        v_max: π [rad/s] per joint (180 °/s). a_max: [rad/s²] per joint; brakes decelerate at it.
        watchdog_trip: [s] without a command after which the controller ends the program.
    """

    dof = 6
    levels = ("velocity",)
    #: The host brakes every watchdog period while it holds, so the RTDE watchdog does not end
    #: the control program between runs.
    keepalive = True

    def __init__(self, host: str, frequency: float = 500.0, model: str = "ur5e", *, a_max: float | None = None) -> None:
        if model not in RTDE_RATE:
            raise ValueError(f"UR model {model!r}: expected one of {', '.join(RTDE_RATE)} (the UR5 / UR5e limits)")
        frequency = float(frequency)
        if not (math.isfinite(frequency) and 0.0 < frequency <= RTDE_RATE[model]):
            raise ValueError(f"RTDE frequency {frequency:g} Hz: the {model} runs RTDE at up to {RTDE_RATE[model]:g} Hz")
        accel = UR5_A_MAX if a_max is None else float(a_max)
        if not (math.isfinite(accel) and 0.0 < accel <= RTDE_ACCELERATION_MAX):
            raise ValueError(f"a_max {accel:g} rad/s²: expected in (0, {RTDE_ACCELERATION_MAX:g}] (ur_rtde's limit)")
        self.host, self.model, self.frequency = host, model, frequency
        self.period = 1.0 / frequency
        self.v_max = np.full(self.dof, UR5_V_MAX)
        self.a_max = np.full(self.dof, accel)
        self.watchdog_frequency = frequency / WATCHDOG_PERIODS  # [Hz]
        self.watchdog_trip = WATCHDOG_PERIODS * self.period  # [s]
        self.notes: list[str] = [
            f"UR {model} over RTDE at {frequency:g} Hz: the controller ends the control program "
            f"{self.watchdog_trip * 1000:g} ms after the last command",
            "velocity level only: UR torque control is beta, torque-level scenes are simulation-only on UR",
        ]
        self.restarts = 0  #: control programs uploaded again after the RTDE watchdog ended one
        self._control: Any = None
        self._receive: Any = None
        self._clock: Callable[[], float] = time.monotonic
        self._sleep: Callable[[float], None] = time.sleep
        self._fed = -math.inf  # host time of the last RTDE input update the watchdog saw [s]
        self._reset_ramp()

    # -- connection -------------------------------------------------------------------------

    def connect(self) -> None:
        """Open both RTDE interfaces, check the arm can move, and set the RTDE watchdog.

        Raises :class:`SoftprioError` without ur_rtde, :class:`ConnectionLostError` when the
        controller cannot be reached or refuses the program, :class:`RobotFaultError` when the arm is
        stopped, unpowered or braked."""
        if self._control is not None:
            return
        try:
            import rtde_control
            import rtde_receive
        except ImportError:
            raise SoftprioError("the UR connection needs ur_rtde: pip install 'softprio[robot]'") from None
        try:
            self._receive = rtde_receive.RTDEReceiveInterface(self.host, self.frequency)
            # Uploads the control program and waits until it runs (e-Series: remote control mode).
            self._control = rtde_control.RTDEControlInterface(self.host, self.frequency)
        except RuntimeError as exc:
            self.close()
            raise ConnectionLostError(f"ur:{self.host}: connecting over RTDE at {self.frequency:g} Hz: {exc}") from None
        try:
            self._ready()
        except BaseException:
            self.close()
            raise

    def _ready(self) -> None:
        what = "connecting"
        if not (self._call(what, self._receive.isConnected) and self._call(what, self._control.isConnected)):
            raise ConnectionLostError(f"ur:{self.host}: {what}: the RTDE connection closed right after opening")
        self._check_faults(what)
        mode = int(self._call(what, self._receive.getRobotMode))
        if mode != ROBOT_MODE_RUNNING:
            raise RobotFaultError(f"ur:{self.host}: robot mode {ROBOT_MODES.get(mode, mode)}, not RUNNING: "
                             "power the arm on and release its brakes")  # fmt: skip
        if not self._call(what, self._control.isProgramRunning):
            raise ConnectionLostError(f"ur:{self.host}: {what}: ur_rtde's control program is not running")
        self._arm_watchdog(what)

    def _arm_watchdog(self, what: str) -> None:
        if not self._call(what, self._control.setWatchdog, self.watchdog_frequency):
            raise ConnectionLostError(f"ur:{self.host}: {what}: the controller refused the RTDE watchdog")
        self._kick(what)

    def _kick(self, what: str) -> None:
        # Never right after an RT command such as speedJ: the kick writes "no command" to the
        # register that carries the command, and a kick that reaches the controller in the same
        # cycle replaces it. speedJ's own package already counts as the watchdog's update.
        if not self._call(what, self._control.kickWatchdog):
            self._refused(what)
        self._fed = self._clock()

    def close(self) -> None:
        """End the control program and disconnect both interfaces (idempotent, never raises)."""
        control, receive = self._control, self._receive
        self._control = self._receive = None
        self._fed = -math.inf
        self._reset_ramp()
        # close runs in finally blocks after failures of any kind, so nothing here may raise.
        if control is not None:
            try:
                if control.isConnected():
                    control.stopScript()  # a still moving arm is stopped by the controller
            except Exception:
                pass
            try:
                control.disconnect()
            except Exception:
                pass
        if receive is not None:
            try:
                receive.disconnect()
            except Exception:
                pass

    # -- state ------------------------------------------------------------------------------

    def state(self) -> tuple[np.ndarray, np.ndarray, float]:
        """(q [rad], q̇ [rad/s], robot time [s] since the controller started): the newest state.

        Raises :class:`ConnectionLostError` when the receive interface is disconnected and
        :class:`RobotFaultError` on a protective or emergency stop."""
        what = "reading the state"
        receive = self._receive
        if receive is None:
            raise ConnectionLostError(f"ur:{self.host}: not connected")
        if not self._call(what, receive.isConnected):
            raise ConnectionLostError(f"ur:{self.host}: {what}: the RTDE receive connection is lost")
        self._check_faults(what)
        q = np.array(self._call(what, receive.getActualQ), dtype=float)
        qd = np.array(self._call(what, receive.getActualQd), dtype=float)
        t = float(self._call(what, receive.getTimestamp))
        if q.shape != (self.dof,) or qd.shape != (self.dof,):
            raise ConnectionLostError(f"ur:{self.host}: {what}: got {q.size} positions and {qd.size} velocities, not 6")
        return q, qd, t

    def _check_faults(self, what: str) -> None:
        receive = self._receive
        if receive is None:
            raise ConnectionLostError(f"ur:{self.host}: not connected")
        if self._call(what, receive.isEmergencyStopped):
            raise RobotFaultError(
                f"ur:{self.host}: {what}: the arm is emergency stopped: release the stop on the pendant"
            )
        if self._call(what, receive.isProtectiveStopped):
            raise RobotFaultError(f"ur:{self.host}: {what}: the arm is protective stopped: unlock it on the pendant")

    # -- commands ---------------------------------------------------------------------------

    def command(self, level: str, values: np.ndarray, duration: float) -> None:
        """Joint velocities ``values`` (6,) [rad/s] at level ``velocity``, via ``speedJ``.

        ``duration`` [s] is checked but cannot be handed to the robot (see the class): the
        command lasts until the next one or until the RTDE watchdog trips. Non-finite values,
        values beyond :attr:`v_max` and other levels raise ValueError and send nothing."""
        if level not in self.levels:
            raise ValueError(f"the UR driver takes level {', '.join(self.levels)}, got {level!r} "
                             "(UR torque control is beta: torque scenes are simulation-only on UR)")  # fmt: skip
        qd = np.array(values, dtype=float)
        if qd.shape != (self.dof,) or not np.isfinite(qd).all():
            raise ValueError(f"velocity command must be 6 finite values [rad/s], got {values!r}")
        if np.any(np.abs(qd) > self.v_max):
            raise ValueError(f"velocity command {qd.tolist()} exceeds the UR5 joint speed limit of π rad/s")
        if not (math.isfinite(duration) and duration >= 0.0):
            raise ValueError(f"duration must be finite and >= 0 [s], got {duration!r}")
        what = "sending a velocity command"
        if self._speed(qd, what):
            return
        if not self._ensure_program(what):
            raise ConnectionLostError(f"ur:{self.host}: {what}: the control program refused speedJ")
        if not self._speed(qd, what):
            raise ConnectionLostError(f"ur:{self.host}: {what}: speedJ refused by the restarted control program")

    def brake(self) -> None:
        """Target zero joint speed, decelerating at :attr:`a_max` (``speedJ`` towards zero).

        Not ``speedStop``: it blocks for the whole deceleration (up to π / a_max) without any
        RTDE input update, so the watchdog would end the program midway whenever that takes
        longer than :attr:`watchdog_trip`. Call it again each period to hold at rest; if the
        control program has ended already, the controller has stopped the arm and this returns."""
        what = "braking"
        if self._speed(np.zeros(self.dof), what):
            return
        self._check_faults(what)
        if not self._call(what, self._require().isConnected):
            raise ConnectionLostError(f"ur:{self.host}: {what}: the RTDE connection is lost")
        if self._call(what, self._control.isProgramRunning):
            raise ConnectionLostError(f"ur:{self.host}: {what}: the control program refused speedJ")
        self._reset_ramp()  # the program ended: the controller stops the arm on its own

    def stop(self) -> None:
        """Brake to rest, end speed mode (``speedStop``) and the control program (``stopScript``);
        the arm then holds where it is. Does nothing when not connected."""
        if self._control is None:
            return
        what = "stopping"
        if self._speeding:
            self._come_to_rest(what)
        if self._call(what, self._control.isProgramRunning):
            self._call(what, self._control.stopScript)

    def move_to(self, q: np.ndarray, speed: float = 0.2) -> None:
        """A joint-space ``moveJ`` to ``q`` (6,) [rad] at ``speed`` (0, 1] of the joint speed and
        acceleration limits (blocking; the watchdog is kicked meanwhile)."""
        target = np.array(q, dtype=float)
        if target.shape != (self.dof,) or not np.isfinite(target).all():
            raise ValueError(f"move_to target must be 6 finite joint positions [rad], got {q!r}")
        if not (math.isfinite(speed) and 0.0 < speed <= 1.0):
            raise ValueError(f"speed must be in (0, 1], got {speed!r}")
        what = "moving to the start"
        control = self._require()
        self._ensure_program(what)
        if self._speeding:  # the speed thread and moveJ must not both command the arm
            self._come_to_rest(what)
        v = min(speed * float(self.v_max.min()), RTDE_SPEED_MAX)
        a = speed * float(self.a_max.min())
        q0, _, _ = self.state()
        distance = float(np.abs(target - q0).max())
        deadline = self._clock() + distance / v + v / a + 5.0
        # Asynchronous, so the watchdog can be kicked while the arm moves.
        if not self._call(what, control.moveJ, target.tolist(), v, a, True):
            self._refused(what)
        self._fed = self._clock()
        while True:
            q_now, qd_now, _ = self.state()
            if np.abs(target - q_now).max() < MOVE_TOLERANCE and np.abs(qd_now).max() < REST_SPEED:
                return
            if self._clock() > deadline:
                self._call(what, control.stopJ, a, False)
                raise RobotFaultError(f"ur:{self.host}: {what}: the arm did not reach {target.tolist()} in time")
            self._kick(what)
            self._sleep(self.period)

    # -- internals --------------------------------------------------------------------------

    def _require(self) -> Any:
        if self._control is None:
            raise ConnectionLostError(f"ur:{self.host}: not connected")
        return self._control

    def _call(self, what: str, fn: Callable[..., Any], *args: Any) -> Any:
        try:
            return fn(*args)
        except RuntimeError as exc:  # ur_rtde's socket and protocol errors (boost, std::runtime_error)
            raise ConnectionLostError(f"ur:{self.host}: {what}: {exc}") from None

    def _refused(self, what: str) -> None:
        """A command returned False: say why (ur_rtde refuses commands during a stop)."""
        self._check_faults(what)
        if not self._call(what, self._require().isConnected):
            raise ConnectionLostError(f"ur:{self.host}: {what}: the RTDE connection is lost")
        raise RobotFaultError(f"ur:{self.host}: {what}: the controller refused the command")

    def _reset_ramp(self) -> None:
        # What speedj's ramp has reached, from the commands sent (not measured: it is the
        # controller's target velocity the next ramp starts from). At rest after a (re)start.
        self._v_ref = np.zeros(self.dof)
        self._target = np.zeros(self.dof)
        self._accel = 0.0
        self._sent_at = 0.0
        self._speeding = False

    def _acceleration(self, qd: np.ndarray, now: float) -> float:
        """speedJ's ``a`` [rad/s²] for target ``qd``: reach it within one period, within a_max.

        ``a`` is the acceleration of the leading joint (the one with the largest speed change);
        speedj scales the others so all arrive together, joint i at ``a·|Δ_i| / |Δ_lead|``.
        Reaching the target in one period keeps the arm at the commanded velocity for (nearly)
        the whole control period, as the controller assumed; the cap keeps every joint within
        a_max, so a larger step is reached later (the ramp is tracked across commands)."""
        gap = self._target - self._v_ref
        lead = float(np.abs(gap).max())
        if lead > 0.0:  # how far the previous ramp got by now
            self._v_ref = self._v_ref + min(1.0, self._accel * (now - self._sent_at) / lead) * gap
        delta = np.abs(qd - self._v_ref)
        lead = float(delta.max())
        if lead == 0.0:
            return float(self.a_max.min())  # nothing to ramp; speedj still wants a > 0
        moving = delta > 0.0
        cap = float(np.min(self.a_max[moving] * lead / delta[moving]))
        return min(lead / self.period, cap)

    def _speed(self, qd: np.ndarray, what: str) -> bool:
        """One ``speedJ``; False when the controller refused it (program ended, a stop)."""
        control = self._require()
        now = self._clock()
        a = self._acceleration(qd, now)
        if not self._call(what, control.speedJ, qd.tolist(), a, self.period):
            return False
        self._target, self._accel, self._sent_at, self._fed = qd.copy(), a, now, now
        self._speeding = True
        return True

    def _ensure_program(self, what: str) -> bool:
        """True when the control program had to be uploaded again after the RTDE watchdog ended
        it; False when it runs. Raises on stops and on a program that ended while commands came."""
        control = self._require()
        self._check_faults(what)
        if not self._call(what, control.isConnected):
            raise ConnectionLostError(f"ur:{self.host}: {what}: the RTDE connection is lost")
        if self._call(what, control.isProgramRunning):
            return False
        if self._clock() - self._fed < self.watchdog_trip:
            raise RobotFaultError(f"ur:{self.host}: {what}: the control program ended while commands came in time "
                             "(a stop on the pendant or a script error: see the controller's log)")  # fmt: skip
        # Only the watchdog can have ended it: the host sent nothing for longer than its trip time.
        if not self._call(what, control.reuploadScript):
            raise ConnectionLostError(f"ur:{self.host}: {what}: could not upload the control program again")
        self._reset_ramp()
        self._arm_watchdog(what)
        self.restarts += 1
        return True

    def _come_to_rest(self, what: str) -> None:
        """Brake with speedJ each period (each one feeds the watchdog) until at rest, then end
        speed mode with ``speedStop``, which at rest returns at once."""
        _, qd, _ = self.state()
        deadline = self._clock() + float(np.abs(qd).max()) / float(self.a_max.min()) + 0.5
        while True:
            self.brake()
            _, qd, _ = self.state()
            if np.abs(qd).max() < REST_SPEED:
                break
            if self._clock() > deadline:
                raise RobotFaultError(f"ur:{self.host}: {what}: the arm still moves at {np.abs(qd).max():.3f} rad/s")
            self._sleep(self.period)
        if self._speeding:
            self._call(what, self._require().speedStop, float(self.a_max.min()))
            self._speeding = False
            self._fed = self._clock()
