"""What the loop checks before it trusts a measurement or sends a command."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: Fault kinds, in the summary's words.
FAULTS = (
    "deadline",  # too many consecutive ticks finished after their deadline
    "controller_exception",  # the tick raised
    "non_finite_command",  # the command had NaN or inf: never sent
    "implausible_command",  # finite, but beyond what the robot can do
    "implausible_state",  # a measured state the robot cannot be in
    "stale_scene",  # the scene's newest measurement is older than the limit
    "connection_lost",  # the robot stopped answering: no stop can be sent
    "robot_fault",  # the robot reported an error of its own
)


class Fault(Exception):  # noqa: N818 - a record of what went wrong, caught by the loop, not an error
    """A fault of one of the :data:`FAULTS` kinds, with what was seen."""

    def __init__(self, kind: str, message: str) -> None:
        assert kind in FAULTS, kind
        super().__init__(message)
        self.kind = kind


@dataclass(frozen=True)
class Plausibility:
    """Bounds beyond which a measurement or a command is refused.

    Attributes:
        speed_factor: a measured joint speed beyond ``speed_factor × v_max`` is implausible.
        position_margin: [rad] a measured position this far beyond a joint limit is implausible.
        command_speed_factor: a velocity target beyond ``command_speed_factor × v_max`` is refused.
        command_acceleration_factor: a command implying more than this × ``a_max`` is refused.
    """

    speed_factor: float = 1.5
    position_margin: float = 0.1
    command_speed_factor: float = 1.05
    command_acceleration_factor: float = 2.0


def check_state(q: np.ndarray, v: np.ndarray, q_min: np.ndarray, q_max: np.ndarray, v_max: np.ndarray,
                p: Plausibility) -> None:  # fmt: skip
    """Raise :class:`Fault` ``implausible_state`` naming the joint, if the state is not finite,
    or a speed or position is beyond what the robot can reach."""
    if not (np.isfinite(q).all() and np.isfinite(v).all()):
        raise Fault("implausible_state", f"measured state is not finite (q {q.tolist()}, v {v.tolist()})")
    fast = np.abs(v) > p.speed_factor * v_max
    if fast.any():
        j = int(np.argmax(np.abs(v) / v_max))
        raise Fault("implausible_state",
                    f"measured speed of joint {j} is {v[j]:.4g} rad/s, beyond {p.speed_factor:g} × its limit "
                    f"{v_max[j]:.3g} rad/s")
    out = (q < q_min - p.position_margin) | (q > q_max + p.position_margin)
    if out.any():
        j = int(np.flatnonzero(out)[0])
        raise Fault("implausible_state",
                    f"measured position of joint {j} is {q[j]:.4g} rad, more than {p.position_margin:g} rad "
                    f"outside [{q_min[j]:.3g}, {q_max[j]:.3g}]")


def check_command(target: np.ndarray, previous: np.ndarray, period: float, v_max: np.ndarray, a_max: np.ndarray,
                  p: Plausibility) -> None:  # fmt: skip
    """Raise :class:`Fault` for a velocity target [rad/s] that is not finite, is beyond the speed
    limits, or changes from ``previous`` faster than the acceleration limits allow."""
    if not np.isfinite(target).all():
        raise Fault("non_finite_command", f"command is not finite: {target.tolist()}")
    fast = np.abs(target) > p.command_speed_factor * v_max
    if fast.any():
        j = int(np.argmax(np.abs(target) / v_max))
        raise Fault("implausible_command", f"velocity target of joint {j} is {target[j]:.4g} rad/s, beyond "
                                           f"{p.command_speed_factor:g} × its limit {v_max[j]:.3g} rad/s")  # fmt: skip
    accel = np.abs(target - previous) / period
    hard = accel > p.command_acceleration_factor * a_max
    if hard.any():
        j = int(np.argmax(accel / a_max))
        raise Fault("implausible_command",
                    f"command asks joint {j} for {accel[j]:.4g} rad/s², beyond {p.command_acceleration_factor:g} × "
                    f"its limit {a_max[j]:.3g} rad/s²")


def check_torque(tau: np.ndarray, tau_max: np.ndarray, factor: float = 1.0) -> None:
    """Raise :class:`Fault` for joint torques [N·m] that are not finite or beyond ``factor × tau_max``."""
    if not np.isfinite(tau).all():
        raise Fault("non_finite_command", f"torque command is not finite: {tau.tolist()}")
    big = np.abs(tau) > factor * tau_max
    if big.any():
        j = int(np.argmax(np.abs(tau) / tau_max))
        raise Fault("implausible_command",
                    f"torque of joint {j} is {tau[j]:.4g} N·m, beyond its limit {tau_max[j]:.3g}")


