"""A fixed-rate loop clock on the monotonic clock, and the process settings a loop asks for."""

from __future__ import annotations

import gc
import os
import time
from collections.abc import Iterator
from contextlib import contextmanager

#: The last part of a period is spun, not slept: a sleep wakes up to ~100 µs late on a
#: general-purpose kernel.
SPIN = 2e-4


class RateClock:
    """Releases ticks every ``period`` [s] on ``time.monotonic``: sleep, then spin to the release.

    A tick that overran its period does not make the next ones late: the clock skips to the
    next free slot and counts the slots skipped (:attr:`skipped`). ``paced=False`` releases at
    once (a virtual clock for lock-step simulation), keeping the same slot arithmetic.
    """

    def __init__(self, period: float, paced: bool = True) -> None:
        if not period > 0:
            raise ValueError(f"period must be > 0 s, got {period}")
        self.period, self.paced = float(period), paced
        self.start = time.monotonic()
        self.slot = -1
        self.skipped = 0

    def restart(self) -> None:
        self.start = time.monotonic()
        self.slot = -1

    def wait(self) -> tuple[int, float]:
        """Block until the next slot's release; return (slot, release time [s])."""
        self.slot += 1
        release = self.start + self.slot * self.period
        if not self.paced:
            return self.slot, release
        now = time.monotonic()
        if now > release + self.period:  # overran: the slots already past are skipped
            missed = int((now - release) // self.period)
            self.skipped += missed
            self.slot += missed
            release += missed * self.period
        if release - now > SPIN:
            time.sleep(release - now - SPIN)
        while time.monotonic() < release:
            pass
        return self.slot, release


@contextmanager
def gc_frozen() -> Iterator[None]:
    """No garbage collection pause inside the loop: everything alive is moved to the permanent
    generation and the collector is off until the loop ends."""
    gc.collect()
    gc.freeze()
    was = gc.isenabled()
    gc.disable()
    try:
        yield
    finally:
        if was:
            gc.enable()
        gc.unfreeze()


def apply_process_settings(cpus: list[int] | None, fifo_priority: int | None) -> list[str]:
    """Pin the process to ``cpus`` and run it SCHED_FIFO at ``fifo_priority`` where permitted;
    the notes say what was done and what was refused (one line each)."""
    notes = []
    if cpus:
        try:
            os.sched_setaffinity(0, cpus)
            notes.append(f"pinned to CPUs {cpus}")
        except (OSError, ValueError) as exc:
            notes.append(f"CPU affinity {cpus} refused: {exc}")
    if fifo_priority is not None:
        try:
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(fifo_priority))
            notes.append(f"SCHED_FIFO priority {fifo_priority}")
        except (OSError, PermissionError) as exc:
            notes.append(f"SCHED_FIFO {fifo_priority} refused ({exc.strerror or exc}): needs CAP_SYS_NICE or an "
                         "rtprio entry in /etc/security/limits.conf")  # fmt: skip
    return notes
