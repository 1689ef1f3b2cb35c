"""softprio — real-time tuning of soft task priorities with quadratic programming.

The method of Zhu et al., "Real-time tuning soft task priorities with quadratic
programming": sub-task controllers give joint accelerations (or velocities), the command
is their weighted sum, and the weights are re-computed every tick by a small QP from global
objectives and constraints.
"""

import os as _os

# MuJoCo picks its OpenGL backend when first imported: offscreen EGL renders camera frames on a
# machine without a display, and softprio opens no MuJoCo window. A user's own choice stands.
_os.environ.setdefault("MUJOCO_GL", "egl")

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
