"""A robot whose driver runs in a host process of its own (:mod:`softprio.connection.host`)."""

from __future__ import annotations

import json
import os
import select
import socket
import subprocess
import sys
import time

import numpy as np

from softprio.connection import wire
from softprio.connection.base import HostReport, JointState, RobotConnection
from softprio.errors import ConnectionLostError, RobotFaultError

#: How long a reply may take before the host counts as gone [s] (a READ is answered in
#: microseconds; a Franka state read without a running motion waits for the next 1 ms packet).
REPLY_TIMEOUT = 0.25


class HostedConnection(RobotConnection):
    """The loop's end of a hosted robot.

    Args:
        kind, host: the driver (``franka`` or ``ur``) and the robot's address.
        options: the driver's keyword arguments (e.g. ``{"realtime": "ignore"}``).
        watchdog: [s] without a command after which the host brakes the robot itself.
        linger: [s] the host holds the robot at rest after the control process is gone.
        connect_timeout: [s] for the host to start and connect to the robot.
        cpus: pin the host process to these CPUs (keep it off the control loop's).
    """

    def __init__(self, kind: str, host: str, options: dict | None = None, watchdog: float = 0.01,
                 linger: float = 0.3, connect_timeout: float = 30.0,
                 cpus: list[int] | None = None) -> None:  # fmt: skip
        self.name = f"{kind}:{host}"
        ours, theirs = socket.socketpair(socket.AF_UNIX, socket.SOCK_SEQPACKET)
        self._board = wire.StateBoard()
        cmd = [sys.executable, "-m", "softprio.connection.host", "--fd", str(theirs.fileno()),
               "--parent", str(os.getpid()), "--driver", kind, "--host", host,
               "--options", json.dumps(options or {}), "--watchdog", repr(watchdog),
               "--linger", repr(linger), "--cpus", ",".join(map(str, cpus or [])),
               "--board", self._board.name]  # fmt: skip
        self._proc = subprocess.Popen(cmd, pass_fds=(theirs.fileno(),), stdin=subprocess.DEVNULL)
        theirs.close()
        self._sock = ours
        self._poller = select.poll()
        self._poller.register(ours, select.POLLIN | select.POLLHUP | select.POLLERR)
        self._seq = 0
        self._closed = False
        self._report = HostReport()
        self.watchdog = float(watchdog)
        try:
            ready = self._receive(connect_timeout, "starting the robot host")
            if ready[0] != wire.READY:
                self._fail(ready)
        except BaseException:  # nothing left behind: the host process, the socket, the shared memory
            self._closed = True
            self.close()
            raise
        info = json.loads(ready[1:].decode())
        self.dof, self.period = int(info["dof"]), float(info["period"])
        self.levels = tuple(info["levels"])
        self.v_max, self.a_max = np.array(info["v_max"]), np.array(info["a_max"])
        self.notes = [n for n in info["notes"].split("; ") if n]
        self.host_pid = self._proc.pid

    def _receive(self, timeout: float, what: str) -> bytes:
        ready, _, _ = select.select([self._sock], [], [], timeout)
        data = self._sock.recv(max(wire.REPLY.size, 4096)) if ready else None
        if not data:
            code = self._proc.poll()
            why = f"the host process exited with code {code}" if code is not None else f"no answer in {timeout:g} s"
            self._closed = True
            raise ConnectionLostError(f"{self.name}: {what}: {why}")
        return data

    def _fail(self, data: bytes) -> None:
        self._closed = True
        text = data[1:].decode(errors="replace")
        if data[0] == wire.FAULT:
            raise RobotFaultError(text)
        raise ConnectionLostError(text if text.startswith(self.name) else f"{self.name}: {text}")

    def _state(self, data: bytes) -> JointState:
        if len(data) != wire.REPLY.size:
            self._fail(data)
        fields = wire.REPLY.unpack(data)
        _, _, t_robot, _, brakes, forwarded, stale, refused, code = fields[:9]
        n, first = self.dof, 9
        q = np.array(fields[first : first + n])
        v = np.array(fields[first + wire.MAX_DOF : first + wire.MAX_DOF + n])
        self._report = HostReport(brakes, forwarded, stale, refused, wire.HOST_STATES[code])
        return JointState(q, v, t_robot, time.monotonic())

    def _ask(self, op: int, values: np.ndarray | None = None, timeout: float = REPLY_TIMEOUT) -> JointState:
        if self._closed:
            raise ConnectionLostError(f"{self.name}: the connection is closed")
        self._seq += 1
        try:
            self._sock.send(wire.request(op, self._seq, values=values))
        except OSError as exc:
            self._closed = True
            raise ConnectionLostError(f"{self.name}: {exc}") from None
        return self._state(self._receive(timeout, "waiting for the robot's state"))

    def read(self) -> JointState:
        """The newest state the host published (no round trip); raises when the host reported a
        lost connection or a fault, or has published nothing for ``REPLY_TIMEOUT``."""
        if self._closed:
            raise ConnectionLostError(f"{self.name}: the connection is closed")
        # A poll, not a non-blocking recv: that would raise (and, with the collector frozen in the
        # loop, leave a traceback cycle behind) on every period.
        pending = self._sock.recv(4096) if self._poller.poll(0) else None
        if pending is not None:  # the host only speaks unasked to say why it is ending
            self._fail(pending if pending else bytes([wire.LOST]) + b"the host process closed the connection")
        fields = self._board.read(REPLY_TIMEOUT)
        now = time.monotonic()
        if fields is None or now - fields[0] > REPLY_TIMEOUT:
            code = self._proc.poll()
            self._closed = True
            why = f"the host process exited with code {code}" if code is not None else "the host stopped publishing"
            raise ConnectionLostError(f"{self.name}: waiting for the robot's state: {why}")
        host_time, t_robot, brakes, forwarded, stale, refused, code = fields[:7]
        n, first = self.dof, 7
        self._report = HostReport(int(brakes), int(forwarded), int(stale), int(refused), wire.HOST_STATES[int(code)])
        q = fields[first : first + n].copy()
        v = fields[first + wire.MAX_DOF : first + wire.MAX_DOF + n].copy()
        return JointState(q, v, t_robot, host_time)

    def send(self, level: str, command: np.ndarray, expiry: float) -> None:
        if level not in self.levels:
            raise ValueError(f"{self.name} takes {', '.join(self.levels)}, not {level!r}")
        if self._closed:
            raise ConnectionLostError(f"{self.name}: the connection is closed")
        self._seq += 1
        try:
            self._sock.send(wire.request(wire.COMMAND, self._seq, expiry, command, level))
        except OSError as exc:
            self._closed = True
            raise ConnectionLostError(f"{self.name}: {exc}") from None

    def hold(self) -> None:
        self._ask(wire.HOLD)

    def move_to(self, q: np.ndarray, timeout: float = 60.0) -> JointState:
        """Move to joint positions ``q`` [rad] point to point at a fifth of the robot's limits
        (blocking; the straight joint-space path is not checked against any obstacle)."""
        return self._ask(wire.MOVE_TO, np.asarray(q, dtype=float), timeout)

    def report(self) -> HostReport:
        return self._report

    def close(self) -> None:
        if not self._closed:
            try:
                self._ask(wire.CLOSE, timeout=5.0)
            except (ConnectionLostError, RobotFaultError):
                pass
        self._closed = True
        self._sock.close()
        try:
            self._proc.wait(timeout=5.0)
        except subprocess.TimeoutExpired:
            self._proc.kill()
            self._proc.wait()
        if self._board is not None:
            self._board.close()
            self._board = None
