"""When a run counts as converged or stalled: one rule, used after a run (softprio.runs.metrics)
and online by the controller's stall recovery (softprio.recovery).

A tick is **stalled** when the objectives are not converged and, over the preceding
:data:`STALL_WINDOW` [s], no position error fell by more than :data:`STALL_POSITION` [m] and no
alignment error by more than :data:`STALL_ALIGNMENT` (the arm rests, creeps or circles short of
the goal). The first window is never stalled: there is no history to judge by.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numba import njit

#: Convergence thresholds: position error [m], axis alignment error g + 1.
POSITION_TOLERANCE = 5e-3
ALIGNMENT_TOLERANCE = 0.02
STALL_WINDOW = 1.0
STALL_POSITION = 2e-3
STALL_ALIGNMENT = 0.01


def tolerances(kinds: Sequence[str]) -> tuple[np.ndarray, np.ndarray]:
    """Per objective kind (``target_distance`` or an alignment), its convergence tolerance and
    the decrease over a window that counts as progress."""
    position = [k == "target_distance" for k in kinds]
    tol = np.array([POSITION_TOLERANCE if p else ALIGNMENT_TOLERANCE for p in position])
    progress = np.array([STALL_POSITION if p else STALL_ALIGNMENT for p in position])
    return tol, progress


def stall_mask(errors: np.ndarray, kinds: Sequence[str], dt: float) -> np.ndarray:
    """Per tick, True where the run is stalled; ``errors`` (T, n_o) the objectives' reported
    errors, ``kinds`` their types, ``dt`` [s] the tick."""
    n = len(errors)
    if n == 0 or not len(kinds):
        return np.zeros(n, dtype=bool)
    w = max(1, round(STALL_WINDOW / dt))
    tol, progress = tolerances(kinds)
    unconverged = np.any(errors > tol, axis=1)
    stalled = np.zeros(n, dtype=bool)
    if n > w:
        fell = errors[:-w] - errors[w:]  # decrease over the window ending at each tick ≥ w
        stalled[w:] = unconverged[w:] & np.all(fell <= progress, axis=1)
    return stalled


class StallMonitor:
    """:func:`stall_mask`, one tick at a time: :meth:`update` with each tick's errors returns
    whether that tick is stalled (the same answer as the mask of the whole run)."""

    def __init__(self, kinds: Sequence[str], dt: float) -> None:
        self.window = max(1, round(STALL_WINDOW / dt))
        self.tolerance, self.progress = tolerances(kinds)
        self._ring = np.zeros((self.window, len(kinds)))
        self._seen = 0
        #: Consecutive stalled ticks up to the last update.
        self.stalled_ticks = 0
        # Load (or compile) the compiled update now, not in the first tick of a control loop.
        _update(np.zeros_like(self._ring), 0, np.zeros(len(kinds)), self.tolerance, self.progress)

    def reset(self) -> None:
        """Forget the history (the next window starts now)."""
        self._seen = 0
        self.stalled_ticks = 0

    def converged(self, errors: np.ndarray) -> bool:
        """True when every error is within its tolerance."""
        return bool(np.all(errors <= self.tolerance))

    def update(self, errors: np.ndarray) -> bool:
        """Record this tick's errors (n_o,) [float64]; True when this tick is stalled."""
        stalled = _update(self._ring, self._seen, errors, self.tolerance, self.progress)
        self._seen += 1
        self.stalled_ticks = self.stalled_ticks + 1 if stalled else 0
        return stalled


@njit(cache=True)
def _update(ring, seen, errors, tolerance, progress):
    """One tick of :class:`StallMonitor` (compiled: it runs on every tick of the control loop,
    where a handful of NumPy reductions would cost several µs)."""
    window = ring.shape[0]
    slot = seen % window
    stalled = False
    if seen >= window and errors.size > 0:
        unconverged, progressed = False, False
        for j in range(errors.size):
            if errors[j] > tolerance[j]:
                unconverged = True
            if ring[slot, j] - errors[j] > progress[j]:  # fell since the tick one window ago
                progressed = True
        stalled = unconverged and not progressed
    for j in range(errors.size):
        ring[slot, j] = errors[j]
    return stalled
