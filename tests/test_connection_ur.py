"""The UR driver against fake ur_rtde modules, and its calls against ur_rtde's real API.

No UR controller or URSim runs here: the fakes below stand in for ``rtde_control`` and
``rtde_receive`` (injected into ``sys.modules``) and record every call. The behaviour tests need
only the fakes; the API test replays the driver's code paths and checks each recorded call
against the overloads in the installed ur_rtde's pybind11 docstrings (skipped without ur_rtde).
"""

# The fakes' handlers carry ur_rtde's camelCase method names.
# ruff: noqa: N802

from __future__ import annotations

import math
import re
import sys
import types
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pytest

from softprio.connection.ur import URDriver
from softprio.errors import ConnectionLostError, RobotFaultError, SoftprioError

HOST = "192.0.2.7"  # TEST-NET-1: never a real robot


@dataclass
class Call:
    iface: str  # "control" or "receive"
    name: str
    args: tuple
    kwargs: dict
    result: Any = None
    raised: bool = False


class Clock:
    """The driver's host clock and sleep, advanced by hand."""

    def __init__(self) -> None:
        self.t = 100.0

    def __call__(self) -> float:
        return self.t

    def sleep(self, dt: float) -> None:
        self.t += dt


@dataclass
class FakeUR:
    """A UR controller as ur_rtde's two interfaces show it. Methods named ``<iface>_<name>``
    answer the interface's calls; a call without one is recorded and returns None."""

    clock: Clock
    calls: list[Call] = field(default_factory=list)
    q: list[float] = field(default_factory=lambda: [0.0, -1.57, 1.57, -1.57, -1.57, 0.0])
    qd: list[float] = field(default_factory=lambda: [0.0] * 6)
    receive_connected: bool = True
    control_connected: bool = True
    program_running: bool = True
    protective: bool = False
    emergency: bool = False
    robot_mode: int = 7
    control_init_error: Exception | None = None
    move_target: list[float] | None = None
    move_reads: int = 0  # state reads before a moveJ arrives (-1: never)

    def _stopped(self) -> bool:
        return self.protective or self.emergency

    # receive interface
    def receive_open(self) -> None:
        self.receive_connected = True

    def receive_isConnected(self) -> bool:
        return self.receive_connected

    def receive_isProtectiveStopped(self) -> bool:
        return self.protective

    def receive_isEmergencyStopped(self) -> bool:
        return self.emergency

    def receive_getRobotMode(self) -> int:
        return self.robot_mode

    def receive_getActualQ(self) -> list[float]:
        if self.move_target is not None:
            if self.move_reads == 0:
                self.q, self.qd, self.move_target = list(self.move_target), [0.0] * 6, None
            elif self.move_reads > 0:
                self.move_reads -= 1
        return list(self.q)

    def receive_getActualQd(self) -> list[float]:
        return list(self.qd)

    def receive_getTimestamp(self) -> float:
        return self.clock.t - 50.0

    def receive_disconnect(self) -> None:
        self.receive_connected = False

    # control interface
    def control_open(self) -> None:  # the constructor uploads the control program and waits for it
        self.control_connected = self.program_running = True

    def control_isConnected(self) -> bool:
        return self.control_connected

    def control_isProgramRunning(self) -> bool:
        return self.program_running

    def control_setWatchdog(self, min_frequency: float) -> bool:
        return self.program_running

    def control_kickWatchdog(self) -> bool:
        return self.program_running and not self._stopped()

    def control_speedJ(self, qd: list[float], acceleration: float, time: float) -> bool:
        ok = self.program_running and not self._stopped()
        if ok:
            self.qd = list(qd)  # the fake arm follows at once
        return ok

    def control_speedStop(self, a: float) -> bool:
        self.qd = [0.0] * 6
        return self.program_running

    def control_moveJ(self, q: list[float], speed: float, acceleration: float, asynchronous: bool) -> bool:
        self.move_target = list(q)
        return self.program_running and not self._stopped()

    def control_stopJ(self, a: float, asynchronous: bool) -> None:
        self.move_target = None
        self.qd = [0.0] * 6

    def control_stopScript(self) -> None:
        self.program_running = False

    def control_reuploadScript(self) -> bool:
        self.program_running = True
        return True

    def control_disconnect(self) -> None:
        self.control_connected = False


def fake_modules(robot: FakeUR) -> tuple[types.ModuleType, types.ModuleType]:
    class Interface:
        iface = ""

        def __init__(self, *args: Any, **kwargs: Any) -> None:
            robot.calls.append(Call(self.iface, "__init__", args, kwargs))
            error = getattr(robot, f"{self.iface}_init_error", None)
            if error is not None:
                robot.calls[-1].raised = True
                raise error
            getattr(robot, f"{self.iface}_open")()

        def __getattr__(self, name: str) -> Any:
            if name.startswith("__"):
                raise AttributeError(name)
            handler = getattr(robot, f"{self.iface}_{name}", None)

            def method(*args: Any, **kwargs: Any) -> Any:
                call = Call(self.iface, name, args, kwargs)
                robot.calls.append(call)
                try:
                    call.result = None if handler is None else handler(*args, **kwargs)
                except BaseException:
                    call.raised = True
                    raise
                return call.result

            return method

    class RTDEControlInterface(Interface):
        iface = "control"

    class RTDEReceiveInterface(Interface):
        iface = "receive"

    control = types.ModuleType("rtde_control")
    control.RTDEControlInterface = RTDEControlInterface
    receive = types.ModuleType("rtde_receive")
    receive.RTDEReceiveInterface = RTDEReceiveInterface
    return control, receive


@pytest.fixture
def clock() -> Clock:
    return Clock()


@pytest.fixture
def robot(monkeypatch: pytest.MonkeyPatch, clock: Clock) -> FakeUR:
    fake = FakeUR(clock)
    control, receive = fake_modules(fake)
    monkeypatch.setitem(sys.modules, "rtde_control", control)
    monkeypatch.setitem(sys.modules, "rtde_receive", receive)
    return fake


def make_driver(clock: Clock, **kwargs: Any) -> URDriver:
    driver = URDriver(HOST, **kwargs)
    driver._clock, driver._sleep = clock, clock.sleep
    return driver


def names(robot: FakeUR, start: int = 0) -> list[tuple[str, str]]:
    return [(c.iface, c.name) for c in robot.calls[start:]]


def speedj_calls(robot: FakeUR) -> list[Call]:
    return [c for c in robot.calls if c.name == "speedJ"]


CONNECT = [("receive", "__init__"), ("control", "__init__"), ("receive", "isConnected"), ("control", "isConnected"),
           ("receive", "isEmergencyStopped"), ("receive", "isProtectiveStopped"), ("receive", "getRobotMode"),
           ("control", "isProgramRunning"), ("control", "setWatchdog"), ("control", "kickWatchdog")]  # fmt: skip
STATE = [("receive", "isConnected"), ("receive", "isEmergencyStopped"), ("receive", "isProtectiveStopped"),
         ("receive", "getActualQ"), ("receive", "getActualQd"), ("receive", "getTimestamp")]  # fmt: skip


# -- behaviour (fakes only) -----------------------------------------------------------------


def test_limits_and_settings() -> None:
    d = URDriver(HOST)
    assert (d.dof, d.levels, d.period) == (6, ("velocity",), 0.002)
    np.testing.assert_array_equal(d.v_max, np.full(6, math.pi))
    np.testing.assert_array_equal(d.a_max, np.full(6, 10.0))
    assert d.watchdog_frequency == 50.0 and d.watchdog_trip == pytest.approx(0.02)
    cb3 = URDriver(HOST, 125.0, "ur5")
    assert cb3.period == 0.008 and cb3.watchdog_frequency == 12.5 and cb3.watchdog_trip == pytest.approx(0.08)
    with pytest.raises(ValueError, match="125 Hz"):
        URDriver(HOST, 500.0, "ur5")
    with pytest.raises(ValueError, match="ur5e"):
        URDriver(HOST, model="ur10e")
    with pytest.raises(ValueError, match="a_max"):
        URDriver(HOST, a_max=50.0)
    assert URDriver(HOST, a_max=2.0).a_max.tolist() == [2.0] * 6


def test_constructor_stores_settings_only(robot: FakeUR) -> None:
    URDriver(HOST)
    assert robot.calls == []


def test_missing_ur_rtde_is_one_line(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setitem(sys.modules, "rtde_control", None)
    with pytest.raises(SoftprioError) as info:
        URDriver(HOST).connect()
    assert "pip install 'softprio[robot]'" in str(info.value) and "\n" not in str(info.value)
    assert not isinstance(info.value, ImportError) and info.value.__suppress_context__


def test_call_sequence(robot: FakeUR, clock: Clock) -> None:
    d = make_driver(clock)
    d.connect()
    q, qd, t = d.state()
    np.testing.assert_array_equal(q, robot.q)
    assert qd.shape == (6,) and t == pytest.approx(clock.t - 50.0)
    for v in (0.01, 0.05, 0.05):
        d.command("velocity", np.full(6, v), 0.01)
        clock.sleep(0.002)
    d.brake()
    d.close()
    assert names(robot) == [*CONNECT, *STATE, *[("control", "speedJ")] * 4, ("control", "isConnected"),
                            ("control", "stopScript"), ("control", "disconnect"), ("receive", "disconnect")]  # fmt: skip
    assert robot.calls[0].args == (HOST, 500.0) and robot.calls[1].args == (HOST, 500.0)
    assert robot.calls[8].args == (50.0,)
    sent = speedj_calls(robot)
    assert [c.args[0] for c in sent] == [[0.01] * 6, [0.05] * 6, [0.05] * 6, [0.0] * 6]
    assert all(c.args[2] == 0.002 for c in sent)
    # From rest 0.01 rad/s within one period (5 rad/s²); then a step larger than a_max·period:
    # capped at a_max and the ramp resumed (half way after one period, 0.02 rad/s left: 10 rad/s²);
    # the brake decelerates at a_max.
    assert [c.args[1] for c in sent] == pytest.approx([5.0, 10.0, 10.0, 10.0])


def test_acceleration_reaches_the_target_in_one_period(robot: FakeUR, clock: Clock) -> None:
    d = make_driver(clock)
    d.connect()
    v = np.array([0.0, 0.004, -0.002, 0.0, 0.001, 0.0])
    d.command("velocity", v, 0.01)
    clock.sleep(0.004)  # a loop period of two RTDE periods: the target was reached
    d.command("velocity", v + 0.003, 0.01)
    d.command("velocity", v + 0.003, 0.01)  # same target at once: the ramp is still under way
    assert [c.args[1] for c in speedj_calls(robot)] == pytest.approx([2.0, 1.5, 1.5])


def test_non_finite_command_is_never_sent(robot: FakeUR, clock: Clock) -> None:
    d = make_driver(clock)
    d.connect()
    for bad in ([math.nan] + [0.0] * 5, [0.0] * 5 + [math.inf], [0.0] * 5, [0.0] * 7, [4.0] + [0.0] * 5):
        with pytest.raises(ValueError):
            d.command("velocity", np.array(bad), 0.01)
    with pytest.raises(ValueError, match="duration"):
        d.command("velocity", np.zeros(6), math.nan)
    assert speedj_calls(robot) == []


def test_torque_level_is_refused(robot: FakeUR, clock: Clock) -> None:
    d = make_driver(clock)
    d.connect()
    with pytest.raises(ValueError, match="velocity"):
        d.command("torque", np.zeros(6), 0.01)
    assert speedj_calls(robot) == []


def test_not_connected_is_connection_lost(robot: FakeUR, clock: Clock) -> None:
    d = make_driver(clock)
    with pytest.raises(ConnectionLostError, match=HOST):
        d.state()
    with pytest.raises(ConnectionLostError, match=HOST):
        d.command("velocity", np.zeros(6), 0.01)
    d.connect()
    robot.receive_connected = False
    with pytest.raises(ConnectionLostError, match=HOST):
        d.state()


def test_protective_and_emergency_stops_are_faults(robot: FakeUR, clock: Clock) -> None:
    d = make_driver(clock)
    d.connect()
    robot.protective = True
    with pytest.raises(RobotFaultError, match="protective"):
        d.state()
    with pytest.raises(RobotFaultError, match="protective"):
        d.command("velocity", np.zeros(6), 0.01)
    with pytest.raises(RobotFaultError, match="protective"):
        d.brake()
    robot.protective, robot.emergency = False, True
    with pytest.raises(RobotFaultError, match="emergency"):
        d.state()
    assert not any(c.name == "reuploadScript" for c in robot.calls)


def test_connect_failures(robot: FakeUR, clock: Clock) -> None:
    robot.control_init_error = RuntimeError("No route to host")
    with pytest.raises(ConnectionLostError, match=rf"ur:{HOST}.*No route to host"):
        make_driver(clock).connect()
    assert names(robot)[-1] == ("receive", "disconnect")  # the receive interface opened first is closed

    robot.control_init_error, robot.robot_mode = None, 3
    start = len(robot.calls)
    with pytest.raises(RobotFaultError, match="POWER_OFF"):
        make_driver(clock).connect()
    assert ("control", "disconnect") in names(robot, start) and ("control", "setWatchdog") not in names(robot, start)

    robot.robot_mode, robot.protective = 7, True
    with pytest.raises(RobotFaultError, match="protective"):
        make_driver(clock).connect()


def test_close_is_idempotent(robot: FakeUR, clock: Clock) -> None:
    d = make_driver(clock)
    d.close()  # never connected
    d.connect()
    d.close()
    d.close()
    assert names(robot).count(("control", "disconnect")) == 1

    def boom(*args: Any) -> None:
        raise RuntimeError("connection reset by peer")

    d = make_driver(clock)
    d.connect()
    robot.control_stopScript = robot.control_disconnect = robot.receive_disconnect = boom
    d.close()  # already gone on the robot's side: nothing raises
    d.close()


def test_stop_brakes_to_rest_then_ends_the_program(robot: FakeUR, clock: Clock) -> None:
    d = make_driver(clock)
    d.connect()
    d.command("velocity", np.full(6, 0.2), 0.01)
    start = len(robot.calls)
    d.stop()
    order = [names(robot, start).index(("control", name)) for name in ("speedJ", "speedStop", "stopScript")]
    assert order == sorted(order)
    assert speedj_calls(robot)[-1].args[0] == [0.0] * 6
    assert [c.args for c in robot.calls if c.name == "speedStop"] == [(10.0,)]
    assert not robot.program_running
    d.stop()  # program already ended: nothing more to stop
    assert names(robot).count(("control", "stopScript")) == 1


def test_watchdog_trip_while_idle_restarts_the_program(robot: FakeUR, clock: Clock) -> None:
    d = make_driver(clock)
    d.connect()
    d.command("velocity", np.full(6, 0.01), 0.01)
    clock.sleep(0.5)
    robot.program_running = False  # the RTDE watchdog ended it while the host sent nothing
    d.brake()  # the controller has stopped the arm: nothing to do, no restart
    start = len(robot.calls)
    d.command("velocity", np.full(6, 0.01), 0.01)
    assert names(robot, start) == [("control", "speedJ"), ("receive", "isEmergencyStopped"),
                                   ("receive", "isProtectiveStopped"), ("control", "isConnected"),
                                   ("control", "isProgramRunning"), ("control", "reuploadScript"),
                                   ("control", "setWatchdog"), ("control", "kickWatchdog"), ("control", "speedJ")]  # fmt: skip
    assert d.restarts == 1 and robot.calls[-1].args[1] == pytest.approx(5.0)  # ramp from rest again


def test_program_ending_while_commands_come_is_a_fault(robot: FakeUR, clock: Clock) -> None:
    d = make_driver(clock)
    d.connect()
    d.command("velocity", np.full(6, 0.01), 0.01)
    clock.sleep(0.004)
    robot.program_running = False  # a stop on the pendant: well within the watchdog's 20 ms
    with pytest.raises(RobotFaultError, match="pendant"):
        d.command("velocity", np.full(6, 0.01), 0.01)
    assert d.restarts == 0 and not any(c.name == "reuploadScript" for c in robot.calls)


def test_move_to_kicks_the_watchdog_until_arrived(robot: FakeUR, clock: Clock) -> None:
    d = make_driver(clock)
    d.connect()
    d.command("velocity", np.full(6, 0.01), 0.01)
    target = [0.1, -1.5, 1.5, -1.5, -1.5, 0.1]
    robot.move_reads = 3
    start = len(robot.calls)
    d.move_to(np.array(target))
    calls = names(robot, start)
    assert calls.index(("control", "speedStop")) < calls.index(("control", "moveJ"))  # speed mode ended first
    move = next(c for c in robot.calls if c.name == "moveJ")
    assert move.args == (target, pytest.approx(0.2 * math.pi), pytest.approx(2.0), True)
    assert calls[calls.index(("control", "moveJ")) :].count(("control", "kickWatchdog")) == 3
    robot.move_reads = -1  # never arrives: stopped, then a fault
    with pytest.raises(RobotFaultError, match="did not reach"):
        d.move_to(np.zeros(6))
    assert names(robot)[-1] == ("control", "stopJ")


# -- ur_rtde's real API ---------------------------------------------------------------------


@dataclass(frozen=True)
class Param:
    name: str
    type: str
    optional: bool


def _split(params: str) -> list[str]:
    """Split at the commas outside brackets."""
    parts, depth, current = [], 0, ""
    for ch in params:
        if ch in "[(<":
            depth += 1
        elif ch in "])>" and not current.endswith("-"):  # "->" is no bracket
            depth -= 1
        if ch == "," and depth == 0:
            parts.append(current.strip())
            current = ""
        else:
            current += ch
    if current.strip():
        parts.append(current.strip())
    return parts


def signatures(doc: str, name: str) -> list[tuple[list[Param], str]]:
    """The overloads a pybind11 docstring lists: (parameters after self, return type)."""
    found = []
    for line in doc.splitlines():
        m = re.match(rf"^(?:\d+\. )?{re.escape(name)}\((.*)\) -> (.+)$", line.strip())
        if not m:
            continue
        params = []
        for part in _split(m.group(1))[1:]:  # drop self
            p = re.match(r"^(\w+): (.+?)(?: = (.+))?$", part)
            assert p, f"unparsed parameter {part!r} in {line!r}"
            params.append(Param(p.group(1), p.group(2), p.group(3) is not None))
        found.append((params, m.group(2).strip()))
    return found


def fits(kind: str, value: Any) -> bool:
    """Whether pybind11 would accept ``value`` for a parameter (or return) of type ``kind``."""
    number = isinstance(value, (int, float)) and not isinstance(value, bool)
    simple = {"float": number, "int": isinstance(value, int) and not isinstance(value, bool),
              "bool": isinstance(value, bool), "str": isinstance(value, str), "None": value is None}  # fmt: skip
    if kind in simple:
        return simple[kind]
    m = re.match(r"^list\[(.+)\]$", kind)
    if m:
        return isinstance(value, (list, tuple)) and all(fits(m.group(1), v) for v in value)
    return True  # an enum or class: not checked


def api_problem(call: Call, classes: dict[str, type]) -> str | None:
    """None when ``call`` matches one overload of the real method, else what is wrong."""
    cls = classes[call.iface]
    real = cls.__init__ if call.name == "__init__" else getattr(cls, call.name, None)
    if real is None:
        return f"{cls.__name__} has no method {call.name!r}"
    overloads = signatures(real.__doc__ or "", call.name)
    if not overloads:
        return f"{cls.__name__}.{call.name}: no signature in its docstring"
    for params, returns in overloads:
        if len(call.args) > len(params):
            continue
        if not all(fits(p.type, a) for p, a in zip(params, call.args, strict=False)):
            continue
        by_name = {p.name: p for p in params[len(call.args) :]}
        if any(k not in by_name or not fits(by_name[k].type, v) for k, v in call.kwargs.items()):
            continue
        if any(not p.optional and p.name not in call.kwargs for p in params[len(call.args) :]):
            continue
        if call.name != "__init__" and not call.raised and not fits(returns, call.result):
            return f"the fake's {call.name} returned {call.result!r}, the real one returns {returns}"
        return None
    listed = "; ".join(f"({', '.join(f'{p.name}: {p.type}' for p in params)})" for params, _ in overloads)
    return f"{cls.__name__}.{call.name}{call.args!r} {call.kwargs!r} matches none of {listed}"


def exercise_driver(monkeypatch: pytest.MonkeyPatch, calls: list[Call]) -> None:
    """Every code path of the driver that calls ur_rtde, against fresh fakes recording into ``calls``."""

    def fresh() -> tuple[FakeUR, Clock]:
        clock = Clock()
        robot = FakeUR(clock, calls)
        control, receive = fake_modules(robot)
        monkeypatch.setitem(sys.modules, "rtde_control", control)
        monkeypatch.setitem(sys.modules, "rtde_receive", receive)
        return robot, clock

    robot, clock = fresh()  # a whole session
    d = make_driver(clock)
    d.connect()
    d.state()
    for v in (0.01, 0.3, 0.0):
        d.command("velocity", np.full(6, v), 0.01)
        clock.sleep(0.002)
    d.brake()
    robot.move_reads = 2
    d.move_to(np.zeros(6))
    d.command("velocity", np.full(6, 0.1), 0.01)
    clock.sleep(0.1)
    robot.program_running = False  # watchdog trip while idle: restart
    d.command("velocity", np.full(6, 0.1), 0.01)
    d.stop()
    d.close()

    robot, clock = fresh()  # faults, refusals, a move that never arrives
    d = make_driver(clock)
    d.connect()
    robot.move_reads = -1
    with pytest.raises(RobotFaultError):
        d.move_to(np.ones(6))
    robot.protective = True
    for action in (d.state, d.brake, lambda: d.command("velocity", np.zeros(6), 0.01)):
        with pytest.raises(RobotFaultError):
            action()
    d.close()

    robot, clock = fresh()  # a controller that cannot be reached
    robot.control_init_error = RuntimeError("No route to host")
    with pytest.raises(ConnectionLostError):
        make_driver(clock).connect()


def test_checker_catches_wrong_calls() -> None:
    rtde_control = pytest.importorskip("rtde_control")
    rtde_receive = pytest.importorskip("rtde_receive")
    classes = {"control": rtde_control.RTDEControlInterface, "receive": rtde_receive.RTDEReceiveInterface}
    good = Call("control", "speedJ", ([0.0] * 6, 1.0, 0.002), {}, True)
    assert api_problem(good, classes) is None
    bad = [Call("control", "speedj", ([0.0] * 6,), {}),  # no such method
           Call("control", "speedJ", ([0.0] * 6, 1.0, 0.002, 5.0), {}),  # one argument too many
           Call("control", "speedJ", (1.0, [0.0] * 6), {}),  # arguments swapped
           Call("control", "moveJ", ([0.0] * 6, 1.0, 1.0, True, 3), {}),  # no overload has 5
           Call("control", "speedStop", (), {"deceleration": 1.0}),  # no such keyword
           Call("receive", "getActualQ", (1,), {}),
           Call("control", "stopScript", (), {}, result=True)]  # fmt: skip  # the fake would lie about the return
    for call in bad:
        assert api_problem(call, classes) is not None, call
    assert len(signatures(rtde_control.RTDEControlInterface.moveJ.__doc__, "moveJ")) == 2


def test_driver_calls_match_ur_rtde_api(monkeypatch: pytest.MonkeyPatch) -> None:
    rtde_control = pytest.importorskip("rtde_control")
    rtde_receive = pytest.importorskip("rtde_receive")
    classes = {"control": rtde_control.RTDEControlInterface, "receive": rtde_receive.RTDEReceiveInterface}
    calls: list[Call] = []
    try:
        exercise_driver(monkeypatch, calls)
        error = None
    except Exception as exc:  # a wrong call may derail the driver: report the calls first
        error = exc
    seen, problems = set(), []
    for call in calls:
        key = (call.iface, call.name, repr(call.args), repr(call.kwargs), repr(call.result))
        if key not in seen:
            seen.add(key)
            problem = api_problem(call, classes)
            if problem:
                problems.append(problem)
    assert problems == []
    if error is not None:
        raise error
    used = {c.name for c in calls}  # every code path ran
    assert used >= {"__init__", "isConnected", "isEmergencyStopped", "isProtectiveStopped", "getRobotMode",
                    "isProgramRunning", "setWatchdog", "kickWatchdog", "getActualQ", "getActualQd", "getTimestamp",
                    "speedJ", "speedStop", "stopScript", "disconnect", "reuploadScript", "moveJ", "stopJ"}  # fmt: skip
    # The driver reaches only these module attributes (the fakes have no others).
    assert hasattr(rtde_control, "RTDEControlInterface") and hasattr(rtde_receive, "RTDEReceiveInterface")
