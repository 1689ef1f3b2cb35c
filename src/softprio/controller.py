"""The soft-priority controller: one tick of the paper's method.

robot.update(q, q̇) → task columns U = [q̈] (or [q̇]) → objective cost c and constraint
rows in α → joint limit rows → tuner → command = U α.

At acceleration level (eq. 12-13) the predicted rate of g is ∂g/∂q (q̇ + U α Δt) + ∂g/∂t,
so c = Δt Σ ε_i ∂g_oi/∂q U and a constraint row is ∂g/∂q U Δt α ≤ −k(g − b) − ∂g/∂t −
∂g/∂q q̇. At velocity level (eq. 23) q̇ = U α and the row is ∂g/∂q U α ≤ −k(g − b) − ∂g/∂t,
with c = Δt Σ ε_i ∂g_oi/∂q U.

At torque level the columns, objectives and rows are those of the acceleration level, and
the command is the inverse dynamics of q̈* = U α: τ = M(q) U α + h(q, q̇), with M by CRBA
and h by RNEA at zero acceleration plus the model's viscous joint damping, i.e.
RNEA(q, q̇, U α) + D q̇ (tested against it and against MuJoCo). τ is affine in α, so the
effort limits are the rows −τ_max − h ≤ M U α ≤ τ_max − h.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Literal, Protocol

import numpy as np

from softprio.errors import MeasurementError, SoftprioError
from softprio.limits import LimitSettings, joint_limit_rows
from softprio.objectives.base import Constraint, Objective
from softprio.robot import Robot
from softprio.scene import Scene
from softprio.tasks.base import Task
from softprio.tuners.base import TuningResult, WeightProblem, WeightTuner

Level = Literal["acceleration", "velocity", "torque"]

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
        alpha: task weights (n_t,).
        result: the tuner's result (status, slack, solve time).
        objective_values: g_o (n_o,) and objective_errors (distance [m], g + 1, ...).
        constraint_values: g_c (n_c,) and constraint_margins b − g (n_c,).
        scene_fallback: True when the measured scene was not finite and the last valid one
            was used instead.
        tick_time: wall time of the tick [s].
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


class Controller(Protocol):
    """Anything that ticks like :class:`SoftPriorityController` (e.g. its compiled form)."""

    def tick(self, q: np.ndarray, v: np.ndarray, scene: Scene) -> TickOutput:
        """The command for joint state (q, q̇) and the measured scene."""
        ...


class SoftPriorityController:
    """Weighted mixture of sub-task controllers with weights from a tuner at every tick."""

    def __init__(
        self,
        robot: Robot,
        tasks: list[Task],
        objectives: list[Objective],
        constraints: list[Constraint],
        tuner: WeightTuner,
        dt: float,
        level: Level = "acceleration",
        limits: LimitSettings | None = None,
    ) -> None:
        if not tasks:
            raise ValueError("the controller needs at least one task")
        if not dt > 0:
            raise ValueError(f"dt must be > 0 s, got {dt}")
        if level not in ("acceleration", "velocity", "torque"):
            raise ValueError(f"control level must be 'acceleration', 'velocity' or 'torque', got {level!r}")
        if level == "torque":
            tau = robot.limits.tau_max
            if not (np.all(tau > 0) and np.all(np.isfinite(tau))):
                bad = [robot.joint_names[j] for j in np.flatnonzero(~((tau > 0) & np.isfinite(tau)))]
                raise ValueError(f"torque level needs finite effort limits > 0; the model has none for joints {bad}")
        names = [t.name for t in tasks]
        if len(set(names)) != len(names):
            raise ValueError(f"task names must be unique, got {names}")
        self.robot = robot
        self.tasks = tasks
        self.objectives = objectives
        self.constraints = constraints
        self.tuner = tuner
        self.dt = float(dt)
        self.level = level
        #: The level of the task columns and kinematic rows (torque shares acceleration's).
        self.motion_level: Literal["acceleration", "velocity"] = "velocity" if level == "velocity" else "acceleration"
        self.limits = limits or LimitSettings()
        self.alpha = np.ones(len(tasks))
        self.columns = np.zeros((robot.nv, len(tasks)))
        self._last_scene: Scene | None = None
        self._bound = False
        self._forecast = None
        self.scene_fallbacks = 0

    @property
    def task_names(self) -> list[str]:
        """Task names in weight order."""
        return [t.name for t in self.tasks]

    def bind(self, scene: Scene) -> None:
        """Resolve every frame/object name against the robot and scene (raises on a bad name)."""
        for item in [
            *self.tasks,
            *(o.function for o in self.objectives),
            *(c.function for c in self.constraints),
        ]:
            item.bind(self.robot, scene)
        self._bound = True

    def _checked_scene(self, scene: Scene) -> tuple[Scene, bool]:
        if scene.is_finite():
            self._last_scene = scene
            return scene, False
        if self._last_scene is None:
            raise MeasurementError("the first measured scene is not finite (NaN or inf)")
        self.scene_fallbacks += 1
        return self._last_scene, True

    def compute_columns(self, scene: Scene) -> np.ndarray:
        """U = [q̈_1 … q̈_nt] (or [q̇_i]) at the current kinematics, (nv, n_t)."""
        U, robot, velocity = self.columns, self.robot, self.motion_level == "velocity"
        for i, task in enumerate(self.tasks):
            U[:, i] = task.velocity(robot, scene) if velocity else task.acceleration(robot, scene)
        return U

    def build_problem(self, scene: Scene) -> tuple[WeightProblem, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """The tick's :class:`WeightProblem` from the columns, with the objective values and
        errors and the constraint values and margins."""
        robot, dt, U = self.robot, self.dt, self.columns
        q, v = robot.q, robot.v
        n_o = len(self.objectives)
        obj_values, obj_errors = np.zeros(n_o), np.zeros(n_o)
        grad = np.zeros(robot.nv)
        for j, objective in enumerate(self.objectives):
            ev = objective.function.evaluate(robot, scene)
            obj_values[j] = ev.value
            obj_errors[j] = objective.function.error(robot, scene)
            grad += objective.weight * ev.gradient
        cost = dt * (grad @ U)

        n_c = len(self.constraints)
        rows = np.zeros((n_c, len(self.tasks)))
        lower, upper = np.full(n_c, -np.inf), np.zeros(n_c)
        con_values, margins = np.zeros(n_c), np.zeros(n_c)
        for j, con in enumerate(self.constraints):
            ev = con.function.evaluate(robot, scene)
            con_values[j] = ev.value
            margins[j] = con.margin(ev.value)
            rhs = -con.gain * (ev.value - con.enforced_bound) - ev.rate
            if self.motion_level == "acceleration":
                rows[j] = dt * (ev.gradient @ U)
                rhs -= ev.gradient @ v
            else:
                rows[j] = ev.gradient @ U
            upper[j] = rhs
            if con.kind == "equality":
                lower[j] = rhs

        A_lim, lo_lim, up_lim, lim_names = joint_limit_rows(U, q, v, robot.limits, dt, self.motion_level, self.limits)
        if self.level == "torque":
            A_tau, lo_tau, up_tau, tau_names = self.torque_rows(U)
            A_lim, lim_names = np.vstack([A_lim, A_tau]), lim_names + tau_names
            lo_lim, up_lim = np.concatenate([lo_lim, lo_tau]), np.concatenate([up_lim, up_tau])
        problem = WeightProblem(
            cost=cost,
            matrix=np.vstack([rows, A_lim]),
            lower=np.concatenate([lower, lo_lim]),
            upper=np.concatenate([upper, up_lim]),
            row_names=[c.function.name for c in self.constraints] + lim_names,
            alpha_prev=self.alpha.copy(),
            columns=U,
            slack_weights=np.concatenate(
                [np.ones(n_c), [ACC_SLACK_WEIGHT if name.startswith("acc") else 1.0 for name in lim_names]]
            ),
        )
        return problem, obj_values, obj_errors, con_values, margins

    def torque_rows(self, U: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[str]]:
        """Effort limits as rows in α at the current state: −τ_max − h ≤ M U α ≤ τ_max − h."""
        robot = self.robot
        robot.update_dynamics()
        tau = robot.limits.tau_max
        names = [f"tau[{j}]" for j in range(robot.nv)]
        return robot.mass_matrix @ U, -tau - robot.bias, tau - robot.bias, names

    def tick(self, q: np.ndarray, v: np.ndarray, scene: Scene) -> TickOutput:
        """Compute the command for joint state (q [rad], q̇ [rad/s]) and the measured scene."""
        start = time.perf_counter()
        if not (np.isfinite(q).all() and np.isfinite(v).all()):
            bad = [self.robot.joint_names[j] for j in np.flatnonzero(~(np.isfinite(q) & np.isfinite(v)))]
            raise MeasurementError(f"joint state is not finite for joints {bad}")
        if not self._bound:
            self.bind(scene)
        scene, fallback = self._checked_scene(scene)
        self.robot.update(q, v)
        U = self.compute_columns(scene)
        problem, obj_values, obj_errors, con_values, margins = self.build_problem(scene)
        if getattr(self.tuner, "needs_forecast", False):
            if self._forecast is None:
                from softprio.forecast import Forecast

                self._forecast = Forecast(self)
            self._forecast.prepare(q, v, U, scene)
            problem.forecast = self._forecast
        result = self.tuner.solve(problem)
        alpha = result.alpha
        if not np.isfinite(alpha).all():
            alpha = np.clip(self.alpha, 0.0, 1.0)
            result.status = "fallback"
        self.alpha = alpha
        acceleration = U @ alpha
        command = acceleration
        if self.level == "torque":  # τ = M q̈* + h with the M and h the effort rows used this tick
            command = self.robot.mass_matrix @ acceleration + self.robot.bias
        if not np.isfinite(command).all():
            raise SoftprioError(
                f"non-finite command from task columns {self.task_names}; inputs were finite, "
                "so this is a bug: please report it with the run's scenario"
            )
        return TickOutput(
            command, alpha.copy(), result, obj_values, obj_errors, con_values, margins, fallback,
            time.perf_counter() - start, acceleration,
        )  # fmt: skip
