"""The messages between the control process and the host process (one socketpair, SOCK_SEQPACKET).

Fixed-size little-endian frames, so a message is one ``send`` and one ``recv`` and nothing is
pickled on the control path. Joint vectors travel as ``MAX_DOF`` doubles.
"""

from __future__ import annotations

import struct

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
