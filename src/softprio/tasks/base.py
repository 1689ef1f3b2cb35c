"""Sub-task controllers (paper eq. 5-7 at acceleration level, eq. 23 at velocity level).

A task has an error e(q, t) ∈ Rᵐ, Jacobian J = ∂e/∂q, drift J̇q̇ (plus the part of ë that
does not depend on q̈) and ∂e/∂t. From them:

- acceleration level: q̈_i = −J⁺ (drift + k_d (J q̇ + ∂e/∂t) + k_p e), which gives
  ë = −k_d ė − k_p e wherever J has full row rank (eq. 4);
- velocity level: q̇_i = −J⁺ (k_p e + ∂e/∂t), which gives ė = −k_p e.

J⁺ is the damped least-squares inverse with damping λ (:func:`damped_least_squares`).
"""

from __future__ import annotations

from abc import ABC
from typing import ClassVar, NamedTuple

import numpy as np

from softprio.encoding import CompiledForm, Slots, reference_arguments
from softprio.errors import UnknownFrameError
from softprio.linalg import SINGULAR_THRESHOLD, damped_least_squares
from softprio.params import LiveParameters
from softprio.robot import Robot
from softprio.scene import Scene

#: Default damped-least-squares damping λ (units of the task error per rad). With λ = 0.01
#: the solution is biased by < 0.1 % where the smallest singular value exceeds 0.3, and the
#: gain is bounded by 1/(2λ) = 50 at singularities.
DEFAULT_DAMPING = 1e-2


class TaskTerms(NamedTuple):
    """Error e, Jacobian J (m×nv), drift (m,) and ∂e/∂t (m,) of a task at one tick.

    The arrays may be views into the robot's per-tick buffers: valid until the next
    :meth:`Robot.update`.
    """

    error: np.ndarray
    jacobian: np.ndarray
    drift: np.ndarray
    error_rate: np.ndarray


class Task(LiveParameters, ABC):
    """One sub-task controller; its output is one column of [q̈] (or [q̇]).

    Gains and references are live (:mod:`softprio.params`): assign them between ticks."""

    #: Whether the task serves an objective, and so gets a sliding column by default
    #: (:func:`softprio.safety.sliding_task_indices`).
    slides: ClassVar[bool] = False
    #: Whether hierarchy columns (:mod:`softprio.hierarchy_columns`) replace the task's column by
    #: its increment over the tasks before it; False keeps its own column (the joint damping
    #: task: a brake for every joint, which a hierarchy would leave no room for).
    in_hierarchy: ClassVar[bool] = True
    _non_negative = ("kp", "kd", "damping", "damping_max")
    _positive = ("singular_threshold",)

    def __init__(
        self,
        name: str,
        kp: float,
        kd: float,
        damping: float = DEFAULT_DAMPING,
        damping_max: float = 0.0,
        singular_threshold: float = SINGULAR_THRESHOLD,
    ) -> None:
        for field, value in (("kp", kp), ("kd", kd), ("damping", damping), ("damping_max", damping_max)):
            if not (np.isfinite(value) and value >= 0):
                raise ValueError(f"task {name!r}: {field} must be finite and ≥ 0, got {value}")
        if not (np.isfinite(singular_threshold) and singular_threshold > 0):
            raise ValueError(f"task {name!r}: singular_threshold must be finite and > 0, got {singular_threshold}")
        self.name = name
        self.kp = float(kp)
        self.kd = float(kd)
        self.damping = float(damping)
        #: Variable damping near singularities (see :func:`softprio.linalg.damped_least_squares`).
        self.damping_max = float(damping_max)
        self.singular_threshold = float(singular_threshold)

    def bind(self, robot: Robot, scene: Scene) -> None:
        """Resolve frame and object names once, before the first tick."""

    def _bind_frame_and_target(self, robot: Robot, scene: Scene, frame: str, target: str) -> None:
        """Track ``frame`` (its slot in ``self._k``) and check that the scene has ``target``,
        for tasks that move a frame relative to a named target."""
        self._k = robot.track(frame)
        if target not in scene.targets:
            raise UnknownFrameError(f"task {self.name!r}: the world has no target {target!r}")

    def compiled_form(self, slots: Slots) -> CompiledForm | None:
        """This task in the compiled tick (:mod:`softprio.encoding`), or None when it has none
        (the controller then ticks on the reference path and says why)."""
        return None

    def terms(self, robot: Robot, scene: Scene) -> TaskTerms:
        """Error, Jacobian, drift and ∂e/∂t at the robot's current kinematics (a task defined by
        its compiled ``rows`` alone needs none: its columns come from them)."""
        raise NotImplementedError(f"task class {type(self).__name__}: define terms() or a compiled rows function")

    def hierarchy_jacobian(self, robot: Robot, scene: Scene) -> np.ndarray | None:
        """The task's Jacobian as hierarchy columns use it (:mod:`softprio.hierarchy_columns`):
        its ``terms()`` Jacobian, or None when it takes no part this tick (``in_hierarchy``
        False, or a task with nothing to do)."""
        if not self.in_hierarchy:
            return None
        return np.atleast_2d(self.terms(robot, scene).jacobian)

    def _column_from_rows(self, robot: Robot, scene: Scene, level: int) -> np.ndarray:
        """The column of a task defined by its compiled ``rows`` (signature: softprio.encoding)."""
        form, ints, q, v, (pos, rot, jac, vel), drift, tgt, obs = reference_arguments(self, robot, scene)
        par = np.concatenate([[self.kp, self.kd, self.damping, self.damping_max, self.singular_threshold],
                              np.asarray(form.floats, dtype=float).ravel()])  # fmt: skip
        nv = robot.nv
        jm, rhs, col = np.zeros((6, nv)), np.zeros(6), np.zeros(nv)
        m = int(type(self).rows(level, q, v, pos, rot, jac, vel, drift, tgt, obs, ints, par, jm, rhs, col))
        if m == 0:
            return col
        return -damped_least_squares(jm[:m], rhs[:m], self.damping, self.damping_max, self.singular_threshold)

    def acceleration(self, robot: Robot, scene: Scene) -> np.ndarray:
        """Joint accelerations q̈_i [rad/s²] of eq. 7."""
        if type(self).terms is Task.terms and hasattr(type(self), "rows"):
            return self._column_from_rows(robot, scene, 0)
        e, jac, drift, de_dt = self.terms(robot, scene)
        rhs = drift + self.kd * (jac @ robot.v + de_dt) + self.kp * e
        return -damped_least_squares(jac, rhs, self.damping, self.damping_max, self.singular_threshold)

    def velocity(self, robot: Robot, scene: Scene) -> np.ndarray:
        """Joint velocities q̇_i [rad/s] of the velocity-level law."""
        if type(self).terms is Task.terms and hasattr(type(self), "rows"):
            return self._column_from_rows(robot, scene, 1)
        e, jac, _, de_dt = self.terms(robot, scene)
        return -damped_least_squares(jac, self.kp * e + de_dt, self.damping, self.damping_max, self.singular_threshold)
