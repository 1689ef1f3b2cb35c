"""Every exception softprio raises on purpose, each saying what is wrong and what to do."""

from __future__ import annotations


class SoftprioError(Exception):
    """Base class of softprio's errors; the CLI prints these as one line."""


class UnknownRobotError(SoftprioError):
    """The robot name is not in example-robot-data, or the URDF/mesh path does not exist."""


class UnknownFrameError(SoftprioError):
    """A task, objective or constraint names a frame the robot model does not have."""


class ScenarioError(SoftprioError):
    """A scenario file or override is malformed; the message names the bad field."""


class MeasurementError(SoftprioError):
    """A measured joint state is not finite; no safe command can be computed from it."""


class SolverError(SoftprioError):
    """The QP backend is unknown, not installed, or failed even on the relaxed problem."""


class StartStateError(SoftprioError):
    """The start state already violates a hard constraint (e.g. starts inside a safety sphere)."""


class NotCompilableError(SoftprioError):
    """The controller uses a part the compiled tick does not implement (the message says which)."""


class ConnectionLostError(SoftprioError):
    """The robot stopped answering or closed the connection; the message says which robot and why."""


class RobotFaultError(SoftprioError):
    """The robot reported an error of its own (a reflex, a protective stop) and is not moving."""


class SoftprioWarning(UserWarning):
    """Something a controller did that a user should know of (a relaxed tick, a start inside a
    safety distance); counted on the controller too (``status_counts``)."""
