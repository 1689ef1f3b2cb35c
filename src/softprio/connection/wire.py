"""The messages between the control process and the host process (one socketpair, SOCK_SEQPACKET).

Fixed-size little-endian frames, so a message is one ``send`` and one ``recv`` and nothing is
pickled on the control path. Joint vectors travel as ``MAX_DOF`` doubles.
"""

from __future__ import annotations

import os
import struct
import time

import numpy as np

MAX_DOF = 16

# Requests (control → host)
READ, COMMAND, HOLD, MOVE_TO, CLOSE = 1, 2, 3, 4, 5
# Replies (host → control)
STATE, DONE, LOST, FAULT, READY = 11, 12, 13, 14, 15

LEVEL_CODES = {"velocity": 1, "torque": 2}

#: op, level, seq, expiry [s, host monotonic], values
REQUEST = struct.Struct(f"<BBxxId{MAX_DOF}d")
#: op, seq, robot time [s], host time [s], watchdog brakes, forwarded, stale, refused, state code, q, v
REPLY = struct.Struct(f"<BxxxIddIIIII{MAX_DOF}d{MAX_DOF}d")
HOST_STATES = ("running", "braking", "holding", "stopped", "lost")


def request(op: int, seq: int = 0, expiry: float = 0.0, values: np.ndarray | None = None, level: str = "") -> bytes:
    v = np.zeros(MAX_DOF)
    if values is not None:
        v[: len(values)] = values
    return REQUEST.pack(op, LEVEL_CODES.get(level, 0), seq, expiry, *v)


def reply(op: int, seq: int, robot_time: float, host_time: float, counters: tuple[int, int, int, int, int],
          q: np.ndarray, v: np.ndarray) -> bytes:  # fmt: skip
    qq, vv = np.zeros(MAX_DOF), np.zeros(MAX_DOF)
    qq[: len(q)], vv[: len(v)] = q, v
    return REPLY.pack(op, seq, robot_time, host_time, *counters, *qq, *vv)


def message(op: int, text: str) -> bytes:
    """A LOST / FAULT / READY reply carrying text (op byte, then UTF-8)."""
    return bytes([op]) + text.encode()


class StateBoard:
    """The newest robot state in shared memory: written by the host at its sampling rate,
    read by the control loop without waiting for the host (a sequence lock: the writer makes
    the counter odd, writes, makes it even; a reader retries while it is odd or has changed).

    Layout (float64): seq, host time of the sample [s], robot time [s], watchdog brakes,
    forwarded, stale, refused, host state code, then q and v (MAX_DOF each).
    """

    FIELDS = 8
    SIZE = (FIELDS + 2 * MAX_DOF) * 8

    def __init__(self, name: str | None = None, other_process: bool = True) -> None:
        """A new board (``name`` None, owned: unlinked by :meth:`close`), or the one called
        ``name``; ``other_process``: it was created by another process, whose resource tracker
        is the one to unlink it."""
        from multiprocessing import shared_memory

        if name is None:
            self._shm = shared_memory.SharedMemory(create=True, size=self.SIZE)
            self.owner = True
        else:
            self._shm = shared_memory.SharedMemory(name=name)
            self.owner = False
        if name is not None and other_process:
            # The control process owns the segment; the host must not unlink it at exit (3.11's
            # resource tracker would): unregister it from this process's tracker.
            try:
                from multiprocessing import resource_tracker

                resource_tracker.unregister(self._shm._name, "shared_memory")
            except (ImportError, KeyError, AttributeError):
                pass
        self.name = self._shm.name
        self.buf = np.ndarray(self.FIELDS + 2 * MAX_DOF, dtype=np.float64, buffer=self._shm.buf)
        if self.owner:
            self.buf[:] = 0.0

    def write(self, host_time: float, robot_time: float, counters: tuple[int, ...], q: np.ndarray,
              v: np.ndarray) -> None:  # fmt: skip
        b, n = self.buf, len(q)
        b[0] += 1.0
        b[1], b[2] = host_time, robot_time
        b[3:8] = counters
        b[8 : 8 + n] = q
        b[8 + MAX_DOF : 8 + MAX_DOF + n] = v
        b[0] += 1.0

    def read(self, timeout: float = 0.25) -> np.ndarray | None:
        """A consistent copy of the fields after seq (None if nothing was ever written, or no
        consistent copy within ``timeout`` [s]: the writer stuck mid-write)."""
        b = self.buf
        end = None
        while True:
            seq = b[0]
            if not seq % 2.0:
                copy = b[1:].copy()
                if b[0] == seq:
                    return copy if seq > 0 else None
            # The writer was preempted mid-write (on a busy machine, for milliseconds): give it the
            # CPU rather than spin against it.
            end = end or time.monotonic() + timeout
            if time.monotonic() > end:
                return None
            os.sched_yield()

    def close(self) -> None:
        self.buf = None  # type: ignore[assignment] - drop the view before the mapping goes
        self._shm.close()
        if self.owner:
            self._shm.unlink()
