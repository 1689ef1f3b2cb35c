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

With :class:`~softprio.safety.SafetySettings` the weights also cover sliding columns (one per
selected objective task, after the task columns) and an infeasible tick may add a joint-space
correction δ to the command (escape authority); see :mod:`softprio.safety`.

With ``columns="hierarchy"`` the task columns are the increments of a strict hierarchy in the
tasks' order instead of each task's own command (:mod:`softprio.hierarchy_columns`).
"""

from __future__ import annotations

import time
import warnings
from typing import Literal

import numpy as np

from softprio.constrained_columns import constrained_hierarchy_columns
from softprio.errors import MeasurementError, SoftprioError, SoftprioWarning
from softprio.hierarchy_columns import hierarchy_columns
from softprio.limits import LimitSettings, joint_limit_rows
from softprio.objectives.base import Constraint, Objective
from softprio.recovery import StallRecovery
from softprio.robot import Robot
from softprio.safety import (
    DESCENT,
    DescentTerm,
    SafetySettings,
    circulation_vector,
    sliding_columns,
    sliding_task_indices,
)
from softprio.scene import Scene
from softprio.tasks.base import Task
from softprio.tick_output import (
    ACC_SLACK_WEIGHT,
    UNIT_CIRCLE_TOLERANCE,
    Controller,
    Implementation,
    Level,
    TickOutput,
    check_joint_state,
    note_status,
    warn_if_start_violates,
)
from softprio.tuners.base import WeightProblem, WeightTuner

#: How the task columns are formed (see :class:`SoftPriorityController`).
ColumnRule = Literal["tasks", "hierarchy", "constrained"]

#: Shared with the compiled tick (softprio.tick_output); importable from here as before.
__all__ = [
    "ACC_SLACK_WEIGHT",
    "UNIT_CIRCLE_TOLERANCE",
    "ColumnRule",
    "Controller",
    "Implementation",
    "Level",
    "SoftPriorityController",
    "TickOutput",
    "check_joint_state",
    "note_status",
    "warn_if_start_violates",
]


def _check_axis_conventions(tasks: list[Task], objectives: list[Objective]) -> None:
    """An axis-alignment objective g = aᵀn is minimised at a = −n (the paper's eq. 17), while
    an axis-alignment task drives its axis towards +n: given the same direction for the same
    frame and axis, the two pull against each other. Raise, saying which to flip."""
    from softprio.objectives import AxisAlignment
    from softprio.tasks import AxisAlignmentTask

    for o in objectives:
        fn = o.function
        if not isinstance(fn, AxisAlignment):
            continue
        for t in tasks:
            if isinstance(t, AxisAlignmentTask) and (t.frame, t.axis) == (fn.frame, fn.axis):
                if float(np.dot(t.direction, fn.direction)) > 0.0:
                    raise ValueError(
                        f"objective {fn.name!r} (direction {fn.direction.round(3).tolist()}) is best at the axis "
                        f"pointing the opposite way, while task {t.name!r} drives it to "
                        f"{t.direction.round(3).tolist()}: give the objective the opposite direction (g = aᵀn is "
                        "minimised at a = −n, the paper's eq. 17)"
                    )


def _link_pose_targets(tasks: list[Task], objectives: list[Objective]) -> None:
    """A pose objective follows the pose task of its frame and target (one source for the target
    rotation), when there is exactly one such task."""
    from softprio.objectives import PoseDistance
    from softprio.tasks import FramePoseTask

    for o in objectives:
        fn = o.function
        if isinstance(fn, PoseDistance):
            same = [t for t in tasks if isinstance(t, FramePoseTask) and (t.frame, t.target) == (fn.frame, fn.target)]
            if len(same) == 1:
                fn.follow(same[0])


class SoftPriorityController:
    """Weighted mixture of sub-task controllers with weights from a tuner at every tick.

    ``columns``: ``tasks`` (each task's own least-squares command, eq. 5-7) or ``hierarchy``
    (what each task adds to the tasks before it in ``tasks``, in their null space:
    :mod:`softprio.hierarchy_columns`; meant with the QP tuner's ``priority`` rule).
    """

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
        safety: SafetySettings | None = None,
        implementation: Implementation = "auto",
        columns: ColumnRule = "tasks",
    ) -> None:
        if columns not in ("tasks", "hierarchy", "constrained"):
            raise ValueError(f"columns must be 'tasks', 'hierarchy' or 'constrained', got {columns!r}")
        if implementation not in ("auto", "compiled", "reference"):
            raise ValueError(f"implementation must be 'auto', 'compiled' or 'reference', got {implementation!r}")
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
        #: ``tasks`` (each task's own column, the paper), ``hierarchy`` (the increments of a
        #: strict hierarchy in the tasks' order, :mod:`softprio.hierarchy_columns`) or
        #: ``constrained`` (those increments with the rows kept at every level,
        #: :mod:`softprio.constrained_columns`).
        self.columns_rule: ColumnRule = columns
        #: Ticks per way the constrained columns' first level met the rows (``posed``,
        #: ``loosened``, ``relaxed``; :func:`softprio.constrained_columns.constrained_hierarchy_columns`).
        self.cascade_counts: dict[str, int] = {}
        _check_axis_conventions(tasks, objectives)
        _link_pose_targets(tasks, objectives)
        self.tasks = tasks
        self.objectives = objectives
        self.constraints = constraints
        self.tuner = tuner
        self.dt = float(dt)
        self.level = level
        #: The level of the task columns and kinematic rows (torque shares acceleration's).
        self.motion_level: Literal["acceleration", "velocity"] = "velocity" if level == "velocity" else "acceleration"
        self.limits = limits or LimitSettings()
        self.safety = safety or SafetySettings()
        #: Tasks that get a sliding column (when ``safety.slide`` and the tuner solves rows).
        self.slide_indices = (
            sliding_task_indices(tasks, self.safety.slide_tasks, self.safety.slide_descent) if self.safety.slide else []
        )
        #: The circulation direction of the sliding columns (softprio.safety.circulation_vector).
        self.circulation = circulation_vector(self.safety, robot.nv)
        #: The stall recovery (``safety.recover`` with a tuner that solves rows), else None.
        self.recovery = (
            StallRecovery(robot, tasks, objectives, constraints, dt, self.safety)
            if self.safety.recover and getattr(tuner, "supports_safety", False)
            else None
        )
        self.alpha = np.ones(self.n_weights)
        self.columns = np.zeros((robot.nv, self.n_weights))
        self._last_scene: Scene | None = None
        #: The last state's constraint rows under constrained columns (see _constraint_rows).
        self._constraint_cache: tuple | None = None
        self._tasks_seen: list[Task] | None = None
        self._pose_tasks: list[Task] = []
        self._bound = False
        self._forecast = None
        self.scene_fallbacks = 0
        #: Ticks per tuner status (``optimal``, ``escape``, ``relaxed``, ``fallback``, ...).
        self.status_counts: dict[str, int] = {}
        #: Asked for: ``auto`` (compiled where every part has a compiled form, else the reference
        #: tick with a SoftprioWarning saying why), ``compiled`` (NotCompilableError if not) or
        #: ``reference``.
        self.requested_implementation: Implementation = implementation
        #: What ticks: ``compiled``, ``reference`` or ``reference (why not compiled)``; decided on
        #: the first tick (the compiled tick is built against the first scene).
        self.implementation = "reference" if implementation == "reference" else "undecided"
        self._compiled = None

    @property
    def scene_names(self) -> tuple[set[str], set[str]]:
        """The targets and the obstacles the tasks, objectives and constraints read from the scene."""
        parts = [*self.tasks, *(o.function for o in self.objectives), *(c.function for c in self.constraints)]
        targets = {t for p in parts if isinstance(t := getattr(p, "target", None), str)}
        obstacles = {o for p in parts if isinstance(o := getattr(p, "obstacle", None), str)}
        return targets, obstacles

    @property
    def task_names(self) -> list[str]:
        """Task names, in the order of their weights."""
        return [t.name for t in self.tasks]

    @property
    def sliding(self) -> list[int]:
        """Indices of the tasks with a sliding column in effect (none unless ``safety.slide``
        is on and the tuner solves the rows)."""
        return self.slide_indices if getattr(self.tuner, "supports_safety", False) else []

    @property
    def escape(self) -> bool:
        """True when infeasible ticks may use escape authority."""
        return self.safety.escape and getattr(self.tuner, "supports_safety", False)

    @property
    def n_weights(self) -> int:
        """Number of weights: tasks, then sliding columns."""
        return len(self.tasks) + len(self.sliding)

    @property
    def weight_names(self) -> list[str]:
        """Names of the weights: the tasks, then ``<task>~slide`` per sliding column (and
        ``objectives~slide`` for the descent column)."""
        return self.task_names + [
            "objectives~slide" if i == DESCENT else f"{self.tasks[i].name}~slide" for i in self.sliding
        ]

    def bind(self, scene: Scene) -> None:
        """Resolve every frame/object name against the robot and scene (raises on a bad name)."""
        for item in [
            *self.tasks,
            *(o.function for o in self.objectives),
            *(c.function for c in self.constraints),
        ]:
            item.bind(self.robot, scene)
        self._bound = True

    def held_targets(self, scene: Scene) -> Scene:
        """``scene`` with the targets a task holds (``FramePoseTask.set_target`` with a position)
        at their held positions; the scene itself when none is held."""
        if self.tasks is not self._tasks_seen:  # the task list was swapped: look again for pose tasks
            from softprio.tasks import FramePoseTask

            self._tasks_seen, self._pose_tasks = self.tasks, [t for t in self.tasks if isinstance(t, FramePoseTask)]
        if not self._pose_tasks:
            return scene
        held = {t.target: t.target_position for t in self._pose_tasks if t.target_position is not None}
        return scene.with_targets(held) if held else scene

    def checked_scene(self, scene: Scene) -> tuple[Scene, bool]:
        scene = self.held_targets(scene)
        scene.check(*self.scene_names)
        if scene.is_finite():
            self._last_scene = scene
            return scene, False
        if self._last_scene is None:
            raise MeasurementError("the first measured scene is not finite (NaN or inf)")
        self.scene_fallbacks += 1
        return self._last_scene, True

    def compute_columns(self, scene: Scene) -> np.ndarray:
        """U = [q̈_1 … q̈_nt] (or [q̇_i]) at the current kinematics, (nv, n_t)."""
        if self.columns.shape[1] != self.n_weights:  # the tuner was swapped after construction
            self.columns = np.zeros((self.robot.nv, self.n_weights))
            self.alpha = np.ones(self.n_weights)
        U, robot, velocity = self.columns, self.robot, self.motion_level == "velocity"
        for i, task in enumerate(self.tasks):
            U[:, i] = task.velocity(robot, scene) if velocity else task.acceleration(robot, scene)
        if self.columns_rule == "hierarchy":
            hierarchy_columns(U, [self._task_jacobian(task, scene) for task in self.tasks])
        elif self.columns_rule == "constrained":
            G, lower, upper, _, loosening, slack_weights = self.joint_rows(scene, effort=False)
            status = constrained_hierarchy_columns(U, [self._task_jacobian(task, scene) for task in self.tasks], G,
                                                   lower, upper, loosening, slack_weights=slack_weights)  # fmt: skip
            self.cascade_counts[status] = self.cascade_counts.get(status, 0) + 1
        return U

    def _task_jacobian(self, task: Task, scene: Scene) -> np.ndarray | None:
        try:
            return task.hierarchy_jacobian(self.robot, scene)
        except NotImplementedError as exc:
            raise SoftprioError(f"columns 'hierarchy' needs each task's Jacobian: task {task.name!r} "
                                f"({type(task).__name__}) defines no terms()") from exc  # fmt: skip

    @property
    def column_ranks(self) -> np.ndarray:
        """Each weight's priority rank (n_t,): its task's index in the task order, −1 for the
        sliding columns (which have none) and, with constrained columns, for a task outside the
        hierarchy (the joint damping: a brake the weights may take, not a level to hold at 1,
        whose full weight would damp every level of the cascade)."""
        ranks = np.arange(len(self.tasks), dtype=float)
        if self.columns_rule == "constrained":
            ranks[[i for i, t in enumerate(self.tasks) if not t.in_hierarchy]] = -1.0
        return np.concatenate([ranks, np.full(len(self.sliding), -1.0)])

    def build_problem(self, scene: Scene) -> tuple[WeightProblem, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """The tick's :class:`WeightProblem` from the columns, with the objective values and
        errors and the constraint values and margins."""
        robot, dt, U = self.robot, self.dt, self.columns
        q, v, nv = robot.joint_positions(robot.q), robot.v, robot.nv
        n_o = len(self.objectives)
        obj_values, obj_errors = np.zeros(n_o), np.zeros(n_o)
        grad, goal_grad, goal_error, goal_rate = np.zeros(nv), np.zeros(nv), 0.0, 0.0
        for j, objective in enumerate(self.objectives):
            ev = objective.function.evaluate(robot, scene)
            obj_values[j] = ev.value
            obj_errors[j] = objective.function.error(robot, scene)
            slope, excess = objective.shaped(ev.value)
            w = objective.weight * slope
            grad += w * ev.gradient
            if objective.function.lowest is not None:
                goal_grad += w * ev.gradient
                goal_error += objective.weight * excess
                goal_rate += w * ev.rate
        if self.recovery is not None and self.recovery.active:  # + w ‖q − q_g‖, constant in time
            weight, q_goal = self.recovery.goal[0], self.recovery.goal[1:]
            offset = q - q_goal
            norm = float(np.linalg.norm(offset))
            direction = offset / norm if norm > 1e-12 else np.zeros(nv)
            grad += weight * direction
            goal_grad += weight * direction
            goal_error += weight * norm

        scale = dt if self.motion_level == "acceleration" else 1.0
        gradients, lower, upper, con_values, margins, tightening = self._constraint_rows(scene)

        nt, slide = len(self.tasks), self.sliding
        if slide:
            rows = zip(self.constraints, con_values, tightening, strict=True)
            enforced = np.array([c.bound - (c.inflation + t) - g for c, g, t in rows])
            inequality = np.array([c.kind == "inequality" for c in self.constraints], dtype=bool)
            tasks = [i for i in slide if i != DESCENT]
            descent = None
            if len(tasks) < len(slide):
                lead = self.tasks[tasks[0]]
                descent = DescentTerm(goal_grad, goal_error, goal_rate + float(goal_grad @ v), lead.kp, lead.kd,
                                      lead.damping)  # fmt: skip
            U[:, nt:], bonus = sliding_columns(
                U[:, tasks], dt * (grad @ U[:, tasks]), gradients, enforced, inequality,
                self.safety.slide_activation, self.safety.slide_circulation, self.circulation, descent,
            )  # fmt: skip
        cost = dt * (grad @ U)
        if slide:
            cost[nt:] += bonus
        rows = scale * (gradients @ U)

        escape = self.escape
        G_lim = None
        if escape:  # the limit rows in joint space (the same rows for columns I), then A = G U
            G_lim, lo_lim, up_lim, lim_names = joint_limit_rows(
                np.eye(nv), q, v, robot.limits, dt, self.motion_level, self.limits
            )
            A_lim = G_lim @ U
        else:
            A_lim, lo_lim, up_lim, lim_names = joint_limit_rows(
                U, q, v, robot.limits, dt, self.motion_level, self.limits
            )
        if self.level == "torque":
            A_tau, lo_tau, up_tau, tau_names = self.torque_rows(U)
            A_lim, lim_names = np.vstack([A_lim, A_tau]), lim_names + tau_names
            lo_lim, up_lim = np.concatenate([lo_lim, lo_tau]), np.concatenate([up_lim, up_tau])
            if escape:
                G_lim = np.vstack([G_lim, robot.mass_matrix])
        problem = WeightProblem(
            cost=cost,
            matrix=np.vstack([rows, A_lim]),
            lower=np.concatenate([lower, lo_lim]),
            upper=np.concatenate([upper, up_lim]),
            row_names=[c.function.name for c in self.constraints] + lim_names,
            alpha_prev=self.alpha.copy(),
            columns=U,
            ranks=self.column_ranks,
            slack_weights=self._slack_weights(lim_names),
            joint_rows=np.vstack([scale * gradients, G_lim]) if escape else None,
            escape_metric=self.escape_metric if escape else None,
            loosening=(
                np.concatenate([np.array([c.gain for c in self.constraints]) * tightening, np.zeros(len(lim_names))])
                if tightening.any()
                else None
            ),
        )
        return problem, obj_values, obj_errors, con_values, margins

    def _constraint_rows(
        self, scene: Scene
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Each constraint's row at the current kinematics: its gradient ∂g/∂q (n_c, nv) and
        bounds (lower, upper) on ∂g/∂q · (dt q̈) at acceleration level (on ∂g/∂q · q̇ at velocity
        level); then its value g, margin and speed-dependent tightening. A constraint outside
        its activation margin is left out (gradient 0, upper = inf)."""
        robot, v, nv = self.robot, self.robot.v, self.robot.nv
        # Constrained columns ask for the rows before the weight QP does, in the same tick: the
        # constraints (collision queries among them) are evaluated once per state and scene.
        key = (id(scene), robot.q.tobytes(), v.tobytes())
        if self._constraint_cache is not None and self._constraint_cache[0] == key:
            return self._constraint_cache[1]
        n_c = len(self.constraints)
        gradients = np.zeros((n_c, nv))
        lower, upper = np.full(n_c, -np.inf), np.zeros(n_c)
        con_values, margins, tightening = np.zeros(n_c), np.zeros(n_c), np.zeros(n_c)
        for j, con in enumerate(self.constraints):
            ev = con.evaluate(robot, scene)
            con_values[j] = ev.value
            margins[j] = con.margin(ev.value)
            tightening[j] = ev.tightening
            if not con.active(ev.value, ev.tightening):  # outside its activation margin: left out
                upper[j] = np.inf
                continue
            gradients[j] = ev.gradient
            rhs = -con.gain * (ev.value - (con.bound - (con.inflation + ev.tightening))) - ev.rate
            if self.motion_level == "acceleration":
                rhs -= ev.gradient @ v
            upper[j] = rhs
            if con.kind == "equality":
                lower[j] = rhs
        rows = gradients, lower, upper, con_values, margins, tightening
        if self.columns_rule == "constrained":
            self._constraint_cache = (key, rows)
        return rows

    def joint_rows(
        self, scene: Scene, effort: bool = True
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[str], np.ndarray | None, np.ndarray]:
        """Every row of the tick's weight QP in joint space, lower ≤ G x ≤ upper with x the joint
        acceleration [rad/s²] (velocity [rad/s] at velocity level): the constraints, the joint
        limits and, at torque level, the effort limits, at the kinematics of the last
        :meth:`Robot.update`; then the rows' names, the room each gives up before slack (the
        speed-dependent tightening times its gain, or None) and their slack weights. The weight
        QP's rows are these for the columns U (A = G U). ``effort`` False leaves the effort rows
        out (the constrained columns' cascade: they stay the weight QP's)."""
        robot, nv = self.robot, self.robot.nv
        q, v = robot.joint_positions(robot.q), robot.v
        scale = self.dt if self.motion_level == "acceleration" else 1.0
        gradients, lower, upper, _, _, tightening = self._constraint_rows(scene)
        G_lim, lo_lim, up_lim, lim_names = joint_limit_rows(np.eye(nv), q, v, robot.limits, self.dt,
                                                            self.motion_level, self.limits)  # fmt: skip
        blocks, lows, ups = [scale * gradients, G_lim], [lower, lo_lim], [upper, up_lim]
        if self.level == "torque" and effort:
            G_tau, lo_tau, up_tau, tau_names = self.torque_rows(np.eye(nv))
            blocks.append(G_tau)
            lows.append(lo_tau)
            ups.append(up_tau)
            lim_names = lim_names + tau_names
        names = [c.function.name for c in self.constraints] + lim_names
        gains = np.array([c.gain for c in self.constraints])
        loosening = np.concatenate([gains * tightening, np.zeros(len(lim_names))]) if tightening.any() else None
        G, lower, upper = np.vstack(blocks), np.concatenate(lows), np.concatenate(ups)
        return G, lower, upper, names, loosening, self._slack_weights(lim_names)

    def _slack_weights(self, limit_names: list[str]) -> np.ndarray:
        """Each row's slack weight: 1, and ACC_SLACK_WEIGHT on acceleration-limit rows."""
        limits = [ACC_SLACK_WEIGHT if name.startswith("acc") else 1.0 for name in limit_names]
        return np.concatenate([np.ones(len(self.constraints)), limits])

    def joint_space_rows(self, scene: Scene) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[str]]:
        """Every row of the tick's weight QP in joint space, lower ≤ G x ≤ upper with x the
        joint acceleration [rad/s²] (velocity [rad/s] at velocity level): the constraints, then
        the joint (and, at torque level, effort) limits, at the kinematics of the last
        :meth:`Robot.update`. These are the weight QP's rows for the columns I (A = G U)."""
        saved = self.columns
        self.columns = np.eye(self.robot.nv)
        try:
            problem = self.build_problem(scene)[0]
        finally:
            self.columns = saved
        return problem.matrix, problem.lower, problem.upper, problem.row_names

    def escape_metric(self) -> np.ndarray:
        """The metric W of the escape correction at the current state: M(q) or I."""
        if self.safety.escape_metric == "identity":
            return np.eye(self.robot.nv)
        if self.level != "torque":  # torque level has computed M for its effort rows already
            self.robot.update_dynamics()
        return self.robot.mass_matrix.copy()

    def torque_rows(self, U: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[str]]:
        """Effort limits as rows in α at the current state: −τ_max − h ≤ M U α ≤ τ_max − h."""
        robot = self.robot
        robot.update_dynamics()
        tau = robot.limits.tau_max
        names = [f"tau[{j}]" for j in range(robot.nv)]
        return robot.mass_matrix @ U, -tau - robot.bias, tau - robot.bias, names

    def tick(self, q: np.ndarray, v: np.ndarray, scene: Scene) -> TickOutput:
        """Compute the command for joint state (q, q̇) and the measured scene: q the configuration
        (nq; [rad] or [m], a continuous joint as (cos θ, sin θ)), q̇ [rad/s or m/s] (nv).

        Ticks compiled (:mod:`softprio.fast`) unless ``implementation="reference"`` or some part
        has no compiled form (see :attr:`implementation`); both give the same command to 1e-9."""
        if self._compiled is None and self.implementation == "undecided":
            self._choose_implementation(scene)
        if self._compiled is not None:
            out = self._compiled.tick(q, v, scene)
            self.scene_fallbacks = self._compiled.scene_fallbacks  # status_counts is one dict for both
            return out
        return self.reference_tick(q, v, scene)

    @property
    def refreshes(self) -> int:
        """Re-encodings of the compiled tick after live parameter changes (0 on the reference path)."""
        return 0 if self._compiled is None else self._compiled.refreshes

    def _choose_implementation(self, scene: Scene) -> None:
        from softprio.errors import NotCompilableError
        from softprio.fast.controller import CompiledController

        try:
            self._compiled = CompiledController(self, scene)
            self.implementation = "compiled"
        except NotCompilableError as exc:
            if self.requested_implementation == "compiled":
                raise
            self.implementation = f"reference ({exc})"
            warnings.warn(f"SoftPriorityController: the reference tick runs: {exc}", SoftprioWarning, stacklevel=3)

    def reference_tick(self, q: np.ndarray, v: np.ndarray, scene: Scene) -> TickOutput:
        """:meth:`tick` on the reference path (NumPy, the tested definition), whatever
        :attr:`implementation` says."""
        start = time.perf_counter()
        check_joint_state(self.robot, q, v)
        if not self._bound:
            self.bind(scene)
        scene, fallback = self.checked_scene(scene)
        self.robot.update(q, v)
        self._constraint_cache = None  # a scene may change in place between ticks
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
        if not np.isfinite(alpha).all() or (result.correction is not None and not np.isfinite(result.correction).all()):
            alpha = np.clip(self.alpha, 0.0, 1.0)
            result.status, result.correction = "fallback", None
        self.alpha = alpha
        if not self.status_counts:
            warn_if_start_violates(problem.row_names[: len(self.constraints)], margins,
                                   [c.kind for c in self.constraints])  # fmt: skip
        note_status(self.status_counts, result.status, "SoftPriorityController")
        acceleration = U @ alpha
        if result.correction is not None:
            acceleration = acceleration + result.correction
        command = acceleration
        if self.level == "torque":  # τ = M q̈* + h with the M and h the effort rows used this tick
            command = self.robot.mass_matrix @ acceleration + self.robot.bias
        if not np.isfinite(command).all():
            raise SoftprioError(
                f"non-finite command from task columns {self.task_names}; inputs were finite, "
                "so this is a bug: please report it with the run's scenario"
            )
        out = TickOutput(
            command, alpha.copy(), result, obj_values, obj_errors, con_values, margins, fallback,
            time.perf_counter() - start, acceleration, result.correction,
        )  # fmt: skip
        if self.recovery is not None:  # after the tick's time: a search runs between ticks
            out.recovering = self.recovery.active
            self.recovery.observe(self.robot.joint_positions(q), obj_errors, scene)
        return out
