"""The host process: owns the robot's driver, forwards the controller's commands, and brakes
the robot by itself when they stop coming.

The control process starts it (:class:`~softprio.connection.hosted.HostedConnection`) and
talks to it over one socketpair (:mod:`softprio.connection.wire`). Keeping the driver out of
the control process means a controller that stalls, raises or is killed outright (SIGKILL) is
not the last thing between the robot and a wrong motion: the host

- forwards a command only before its expiry, and drops it (counted) after; refuses a
  non-finite one (counted) and brakes;
- sends a brake itself when no command came for ``watchdog`` seconds (counted), and resumes
  when commands come again;
- when the control process is gone (its end of the socket closed, or its pid no longer the
  parent), brakes to rest, holds for ``linger`` seconds and releases the robot.

The driver's own dead-man (a command held for a bounded time) acts even if this process
stalls; the robot's protocol (libfranka: 20 missed 1 ms packets; UR: the RTDE watchdog) acts
if both are gone.

Run as ``python -m softprio.connection.host --fd FD --parent PID --driver KIND --host HOST``.
"""

from __future__ import annotations

import argparse
import json
import os
import select
import socket
import sys
import time

import numpy as np

from softprio.connection import wire
from softprio.errors import ConnectionLostError, RobotFaultError

#: Joint speed below which the arm counts as at rest [rad/s].
REST_SPEED = 0.005


def make_driver(kind: str, host: str, options: dict):
    if kind == "franka":
        from softprio.connection.franka import FrankaDriver

        return FrankaDriver(host, **options)
    if kind == "ur":
        from softprio.connection.ur import URDriver

        return URDriver(host, **options)
    raise ValueError(f"unknown driver {kind!r}")


class Host:
    """The host's loop around one driver (see the module's docstring)."""

    def __init__(self, driver, sock: socket.socket, parent: int, watchdog: float, linger: float,
                 board: wire.StateBoard | None = None) -> None:  # fmt: skip
        self.driver, self.sock, self.parent, self.board = driver, sock, parent, board
        #: How often the state is published on the board [s]: the driver's own period.
        self.sample_period = float(driver.period)
        self.watchdog, self.linger = float(watchdog), float(linger)
        self.brakes = self.forwarded = self.stale = self.refused = 0
        self.state = "holding"  # nothing commanded yet
        self.last_command = self.last_keepalive = time.monotonic()
        self.dof = driver.dof
        self.keepalive = bool(getattr(driver, "keepalive", False))

    def counters(self) -> tuple[int, int, int, int, int]:
        return self.brakes, self.forwarded, self.stale, self.refused, wire.HOST_STATES.index(self.state)

    def _state_reply(self, seq: int) -> bytes:
        q, v, t_robot = self.driver.state()
        return wire.reply(wire.STATE, seq, t_robot, time.monotonic(), self.counters(), q, v)

    def publish(self) -> None:
        """The driver's newest state onto the board."""
        q, v, t_robot = self.driver.state()
        self.board.write(time.monotonic(), t_robot, self.counters(), q, v)

    def _handle(self, data: bytes) -> bool:
        """One request; False when the host should end."""
        op, level, seq, expiry, *values = wire.REQUEST.unpack(data)
        if op == wire.READ:
            self.sock.send(self._state_reply(seq))
        elif op == wire.COMMAND:
            now = time.monotonic()
            self.last_command = now
            if now > expiry:
                self.stale += 1
                return True
            name = "velocity" if level == wire.LEVEL_CODES["velocity"] else "torque"
            command = np.array(values[: self.dof])
            if not np.isfinite(command).all():  # the loop checks first; this is the last line
                self.refused += 1
                self.driver.brake()
                self.state = "braking"
                return True
            self.driver.command(name, command, expiry - now)
            self.forwarded += 1
            self.state = "running"
        elif op == wire.HOLD:
            self.driver.brake()
            self.state = "holding"
            self.sock.send(self._state_reply(seq))
        elif op == wire.MOVE_TO:
            self.driver.move_to(np.array(values[: self.dof]))
            self.state = "holding"
            self.sock.send(self._state_reply(seq))
        elif op == wire.CLOSE:
            self.driver.stop()
            self.state = "stopped"
            self.sock.send(self._state_reply(seq))
            return False
        return True

    def _orphaned(self) -> None:
        """The control process is gone: brake to rest, hold, release the robot."""
        self.driver.brake()
        self.brakes += 1
        end = time.monotonic() + 2.0
        while time.monotonic() < end:
            _, v, _ = self.driver.state()
            if np.abs(v).max() < REST_SPEED:
                break
            time.sleep(0.002)
        time.sleep(self.linger)
        self.driver.stop()

    def run(self) -> None:
        poller = select.poll()
        poller.register(self.sock, select.POLLIN | select.POLLHUP | select.POLLERR)
        next_sample = time.monotonic()
        while True:
            if self.board is not None:
                now = time.monotonic()
                if now >= next_sample:
                    self.publish()
                    next_sample = max(next_sample + self.sample_period, now)
                timeout = min(self.watchdog, max(next_sample - time.monotonic(), 0.0))
            else:
                timeout = self.watchdog
            events = poller.poll(timeout * 1000.0)
            if events:
                data = self.sock.recv(wire.REQUEST.size)
                if not data:  # the control process closed its end: it is gone
                    return self._orphaned()
                if not self._handle(data):
                    return None
            elif os.getppid() != self.parent:
                return self._orphaned()
            now = time.monotonic()
            if self.state == "running" and now - self.last_command > self.watchdog:
                self.driver.brake()
                self.brakes += 1
                self.state = "braking"
            elif self.keepalive and self.state != "running" and now - self.last_keepalive > self.watchdog / 2:
                # a robot whose own watchdog needs a command every few periods (UR)
                self.driver.brake()
                self.last_keepalive = time.monotonic()


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--fd", type=int, required=True)
    p.add_argument("--parent", type=int, required=True)
    p.add_argument("--driver", required=True)
    p.add_argument("--host", required=True)
    p.add_argument("--options", default="{}")
    p.add_argument("--watchdog", type=float, default=0.01, help="[s] without a command before the host brakes")
    p.add_argument("--linger", type=float, default=0.3, help="[s] held at rest after the controller is gone")
    p.add_argument("--cpus", default="", help="comma-separated CPUs to pin this process to")
    p.add_argument("--board", default="", help="shared-memory state board to publish on (wire.StateBoard)")
    a = p.parse_args(argv)
    if a.cpus:
        os.sched_setaffinity(0, [int(c) for c in a.cpus.split(",")])
    sock = socket.socket(fileno=a.fd)
    try:
        driver = make_driver(a.driver, a.host, json.loads(a.options))
        driver.connect()
    except Exception as exc:
        sock.send(wire.message(wire.LOST, f"{exc}"))
        return 1
    notes = "; ".join(getattr(driver, "notes", []))
    limits = json.dumps({
        "v_max": list(map(float, driver.v_max)), "a_max": list(map(float, driver.a_max)), "period": driver.period,
        "dof": driver.dof, "levels": list(driver.levels), "notes": notes,
    })  # fmt: skip
    board = wire.StateBoard(a.board) if a.board else None
    host = Host(driver, sock, a.parent, a.watchdog, a.linger, board)
    try:
        if board is not None:
            host.publish()  # a state on the board before the control process reads it
        sock.send(wire.message(wire.READY, limits))
        host.run()
    except Exception as exc:
        op = wire.FAULT if isinstance(exc, RobotFaultError) else wire.LOST
        if not isinstance(exc, (ConnectionLostError, RobotFaultError)):
            exc = ConnectionLostError(f"the robot host failed: {type(exc).__name__}: {exc}")
        try:
            sock.send(wire.message(op, str(exc)))
        except OSError:
            pass
        return 1
    finally:
        driver.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
