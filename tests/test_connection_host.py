"""The host process's loop (softprio.connection.host.Host) around a fake driver: commands
forwarded before their expiry and dropped after, non-finite ones refused, a brake when commands
stop, a brake to rest and release when the control side goes, the state board's sequence lock."""

from __future__ import annotations

import socket
import threading
import time

import numpy as np
import pytest

from softprio.connection import wire
from softprio.connection.host import Host

PERIOD = 0.002


class FakeDriver:
    """A 7-joint velocity robot that follows its last command exactly; records every call."""

    dof, levels, period = 7, ("velocity",), 0.001
    v_max, a_max = np.full(7, 2.0), np.full(7, 10.0)

    def __init__(self, keepalive: bool = False) -> None:
        self.calls: list[tuple[str, np.ndarray | None]] = []
        self.v = np.zeros(7)
        self.keepalive = keepalive
        self.lock = threading.Lock()

    def state(self):
        with self.lock:
            return np.zeros(7), self.v.copy(), time.monotonic()

    def command(self, level, values, duration):
        with self.lock:
            self.calls.append(("command", np.array(values)))
            self.v = np.array(values)

    def brake(self):
        with self.lock:
            self.calls.append(("brake", None))
            self.v = np.zeros(7)

    def stop(self):
        self.calls.append(("stop", None))

    def move_to(self, q):
        self.calls.append(("move_to", np.array(q)))

    def names(self) -> list[str]:
        with self.lock:
            return [c[0] for c in self.calls]


@pytest.fixture
def hosted():
    """A Host on a thread, the control side's end of its socket, the driver and the board."""
    ours, theirs = socket.socketpair(socket.AF_UNIX, socket.SOCK_SEQPACKET)
    board = wire.StateBoard()
    driver = FakeDriver()
    host = Host(driver, theirs, parent=__import__("os").getppid(), watchdog=0.01, linger=0.0,
                board=wire.StateBoard(board.name, other_process=False))  # fmt: skip
    thread = threading.Thread(target=host.run, daemon=True)
    thread.start()
    yield ours, driver, host, board, thread
    ours.close()
    thread.join(5)
    board.close()


def send(sock, values, expiry_in=3 * PERIOD, seq=1):
    sock.send(wire.request(wire.COMMAND, seq, time.monotonic() + expiry_in, np.asarray(values), "velocity"))


def test_commands_are_forwarded_and_the_state_published(hosted):
    sock, driver, host, board, _ = hosted
    for k in range(20):
        send(sock, np.full(7, 0.01 * k), seq=k)
        time.sleep(PERIOD)
    time.sleep(0.003)
    fields = board.read()
    assert host.forwarded == 20 and driver.names()[:20] == ["command"] * 20
    np.testing.assert_allclose(fields[7 + wire.MAX_DOF : 7 + wire.MAX_DOF + 7], np.full(7, 0.19))  # v on the board
    assert time.monotonic() - fields[0] < 0.05  # sampled at the driver's period


def test_a_command_after_its_expiry_is_dropped_and_a_non_finite_one_refused(hosted):
    sock, driver, host, _, _ = hosted
    send(sock, np.full(7, 0.1), expiry_in=-0.001)
    send(sock, np.full(7, np.nan))
    time.sleep(0.005)
    assert host.stale == 1 and host.refused == 1 and host.forwarded == 0
    assert "command" not in driver.names() and driver.names()[0] == "brake"


def test_the_watchdog_brakes_when_commands_stop_and_forwarding_resumes(hosted):
    sock, driver, host, _, _ = hosted
    for _ in range(5):
        send(sock, np.full(7, 0.2))
        time.sleep(PERIOD)
    time.sleep(0.05)  # a stall of the controller
    assert host.brakes == 1 and host.state == "braking" and np.all(driver.v == 0)
    send(sock, np.full(7, 0.1))
    time.sleep(0.003)
    assert host.state == "running" and driver.names()[-1] == "command"


def test_when_the_control_side_goes_the_host_brakes_and_releases_the_robot(hosted):
    sock, driver, _, _, thread = hosted
    send(sock, np.full(7, 0.3))
    time.sleep(0.003)
    sock.close()  # what SIGKILL of the control process does to its end
    thread.join(2.0)
    assert not thread.is_alive()
    assert driver.names()[-2:] == ["brake", "stop"] and np.all(driver.v == 0)


def test_close_stops_the_robot_and_replies_with_its_state(hosted):
    sock, driver, host, _, thread = hosted
    sock.send(wire.request(wire.CLOSE, 7))
    reply = wire.REPLY.unpack(sock.recv(wire.REPLY.size))
    assert reply[0] == wire.STATE and reply[1] == 7
    thread.join(2.0)
    assert not thread.is_alive() and driver.names()[-1] == "stop" and host.state == "stopped"


def test_a_robot_that_needs_keepalive_gets_a_brake_while_the_host_holds():
    ours, theirs = socket.socketpair(socket.AF_UNIX, socket.SOCK_SEQPACKET)
    driver = FakeDriver(keepalive=True)
    host = Host(driver, theirs, parent=__import__("os").getppid(), watchdog=0.01, linger=0.0)
    thread = threading.Thread(target=host.run, daemon=True)
    thread.start()
    time.sleep(0.1)
    ours.close()
    thread.join(2.0)
    assert driver.names().count("brake") >= 5  # about one per half watchdog period


def test_the_board_reader_never_sees_a_half_written_state():
    board = wire.StateBoard()
    reader = wire.StateBoard(board.name, other_process=False)
    stop = threading.Event()

    def write():
        k = 0
        while not stop.is_set():
            k += 1
            board.write(float(k), float(k), (k, k, k, k, k), np.full(7, float(k)), np.full(7, -float(k)))

    writer = threading.Thread(target=write)
    writer.start()
    try:
        for _ in range(2000):
            f = reader.read()
            if f is None:
                continue
            k = f[0]
            assert f[1] == k and np.all(f[2:7] == k)
            assert np.all(f[7 : 7 + 7] == k) and np.all(f[7 + wire.MAX_DOF : 7 + wire.MAX_DOF + 7] == -k)
    finally:
        stop.set()
        writer.join()
        reader.close()
        board.close()
