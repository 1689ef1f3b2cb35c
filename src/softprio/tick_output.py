"""What a tick returns, and the checks and counts both tick paths (reference and compiled) share."""

from __future__ import annotations

# A tick's first warning would otherwise import linecache (and tokenize) to print its source
# line: about 1.3 ms inside that tick.
import linecache  # noqa: F401
import warnings
from dataclasses import dataclass
from typing import Literal, Protocol

import numpy as np

from softprio.errors import MeasurementError, SoftprioWarning
from softprio.robot import Robot
from softprio.scene import Scene
from softprio.tuners.base import TuningResult

Level = Literal["acceleration", "velocity", "torque"]
Implementation = Literal["auto", "compiled", "reference"]

#: Relative slack penalty of acceleration-limit rows in infeasible ticks (see QPTuner).
ACC_SLACK_WEIGHT = 1e-2


@dataclass
class TickOutput:
    """What one tick produced.

    Attributes:
        command: joint accelerations [rad/s²], velocities [rad/s] or torques [N·m] (nv,), by
            control level; always finite.
        acceleration: the commanded joint accelerations q̈* = U α [rad/s²] at acceleration and
            torque level; the commanded velocities at velocity level.
        alpha: weights (n_w,): the task weights, then those of the sliding columns.
        result: the tuner's result (status, slack, solve time).
        objective_values: g_o (n_o,) and objective_errors (distance [m], g + 1, ...).
        constraint_values: g_c (n_c,) and constraint_margins b − g (n_c,).
        scene_fallback: True when the measured scene was not finite and the last valid one
            was used instead.
        tick_time: wall time of the tick [s].
        correction: the escape correction δ added to U α (nv,) [rad/s², rad/s], or None.
        recovering: True when the stall recovery's term w ‖q − q_g‖ was in this tick's
            objective (:mod:`softprio.recovery`).
    """

    command: np.ndarray
    alpha: np.ndarray
    result: TuningResult
    objective_values: np.ndarray
    objective_errors: np.ndarray
    constraint_values: np.ndarray
    constraint_margins: np.ndarray
    scene_fallback: bool
    tick_time: float
    acceleration: np.ndarray | None = None
    correction: np.ndarray | None = None
    recovering: bool = False


def note_status(counts: dict[str, int], status: str, who: str) -> None:
    """Count a tick's tuner status; warn (once per kind and controller) when the constraints
    could not all be kept (``relaxed``) or the tuner failed (``fallback``)."""
    counts[status] = counts.get(status, 0) + 1
    if status in ("relaxed", "fallback") and counts[status] == 1:
        what = "needed slack on some rows" if status == "relaxed" else "found no solution; α was kept"
        warnings.warn(
            f"{who}: a tick's weight QP {what} (status {status!r}); see status_counts and the rows in "
            "TuningResult.violated_rows. Further such ticks are counted, not warned.",
            SoftprioWarning,
            stacklevel=3,
        )


def warn_if_start_violates(names: list[str], margins: np.ndarray, kinds: list[str]) -> None:
    """Warn when the first tick's state already violates an inequality constraint."""
    rows = zip(names, margins, kinds, strict=True)
    bad = [f"{n} ({-m * 1000:.1f} mm)" for n, m, k in rows if k == "inequality" and m < 0]
    if bad:
        warnings.warn(f"the first tick's state violates {', '.join(bad)}", SoftprioWarning, stacklevel=3)


class Controller(Protocol):
    """Anything that ticks like :class:`SoftPriorityController` (e.g. its compiled form)."""

    def tick(self, q: np.ndarray, v: np.ndarray, scene: Scene) -> TickOutput:
        """The command for joint state (q, q̇) and the measured scene."""
        ...


def check_joint_state(robot: Robot, q: np.ndarray, v: np.ndarray) -> None:
    """Raise :class:`MeasurementError` naming what is wrong with a measured joint state: its
    sizes (q: nq, q̇: nv) or its non-finite joints."""
    if np.shape(q) != (robot.nq,) or np.shape(v) != (robot.nv,):
        raise MeasurementError(
            f"joint state of shapes q {np.shape(q)}, v {np.shape(v)}; robot {robot.name!r} needs q ({robot.nq},) "
            f"and v ({robot.nv},)"
        )
    finite = np.isfinite(robot.joint_positions(q)) & np.isfinite(v)
    if not finite.all():
        bad = [robot.joint_names[j] for j in np.flatnonzero(~finite)]
        raise MeasurementError(f"joint state is not finite for joints {bad}")
    check_unit_circle(robot, q)


def check_unit_circle(robot: Robot, q: np.ndarray) -> None:
    """Raise :class:`MeasurementError` naming the continuous joints whose (cos θ, sin θ) in q is
    off the unit circle (by more than :data:`UNIT_CIRCLE_TOLERANCE`)."""
    if robot.continuous.size:
        c = robot.circle_q
        off = np.abs(np.hypot(q[c], q[c + 1]) - 1.0) > UNIT_CIRCLE_TOLERANCE
        if off.any():
            bad = [robot.joint_names[j] for j in robot.continuous[off]]
            raise MeasurementError(
                f"continuous joints {bad}: (cos θ, sin θ) is off the unit circle by more than "
                f"{UNIT_CIRCLE_TOLERANCE:g}; build q with robot.configuration(angles) or pin.normalize"
            )


#: How far a continuous joint's (cos θ, sin θ) may be from unit length in a measured state.
UNIT_CIRCLE_TOLERANCE = 1e-6
