"""softprio — real-time tuning of soft task priorities with quadratic programming.

The method of Zhu et al., "Real-time tuning soft task priorities with quadratic
programming": sub-task controllers give joint accelerations (or velocities), the command
is their weighted sum, and the weights are re-computed every tick by a small QP from global
objectives and constraints.
"""

from softprio import objectives, sim, tasks, tuners
from softprio.controller import SoftPriorityController, TickOutput
from softprio.errors import (
    MeasurementError,
    ScenarioError,
    SoftprioError,
    SolverError,
    StartStateError,
    UnknownFrameError,
    UnknownRobotError,
)
from softprio.limits import LimitSettings
from softprio.robot import Robot, available_robots
from softprio.scene import Scene
from softprio.version import __version__

__all__ = [
    "LimitSettings",
    "MeasurementError",
    "Robot",
    "ScenarioError",
    "Scene",
    "SoftPriorityController",
    "SoftprioError",
    "SolverError",
    "StartStateError",
    "TickOutput",
    "UnknownFrameError",
    "UnknownRobotError",
    "__version__",
    "available_robots",
    "objectives",
    "sim",
    "tasks",
    "tuners",
]
