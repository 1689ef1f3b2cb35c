"""A compiled controller with the reference controller's exact behaviour and API.

:class:`CompiledController` wraps a :class:`~softprio.controller.SoftPriorityController`:
the kinematics pass is the same Pinocchio call, everything from task columns to the QP
matrices is one Numba kernel (:mod:`softprio.fast.kernel`) writing into preallocated
buffers, and DAQP is called natively. Infeasible ticks go through the reference tuner's
relaxation, so statuses, slack and α match the reference path.

Supported: every built-in task, objective and constraint, all three control levels (at
torque level the effort rows and the inverse dynamics are Pinocchio calls after the
kernel), the QP tuner with the ``daqp`` solver, and fixed weights.
:func:`compile_controller` says exactly why when something is not supported.
"""

from __future__ import annotations

import sys
import time
import warnings
from collections.abc import Callable

import daqp
import numpy as np
import pinocchio as pin

from softprio import params
from softprio.constrained_columns import CASCADE_SLACK_WEIGHT, ROW_MARGIN, WIDENING_RIDGE
from softprio.encoding import INTS, TASK_HEAD, USER, CompiledForm, SceneSlots
from softprio.errors import MeasurementError, NotCompilableError, SoftprioError
from softprio.fast import cache, constrained, daqp_native, extension, inputs, kernel, layout, torque
from softprio.hierarchy_columns import HIERARCHY_DAMPING
from softprio.inplace import read_placements
from softprio.limits import joint_limit_rows
from softprio.objectives.base import GlobalFunction
from softprio.objectives.collision_clearance import FAR
from softprio.scene import Scene
from softprio.tasks import PostureTask, Task
from softprio.tick_output import (
    ACC_SLACK_WEIGHT,
    Controller,
    TickOutput,
    check_joint_state,
    check_unit_circle,
    note_status,
    warn_if_start_violates,
)
from softprio.tuners import QPTuner, TuningResult, WeightProblem
from softprio.tuners.qp import PRIORITY_RIDGE


def _task_form(task: Task, slots: SceneSlots) -> tuple[CompiledForm, int]:
    """A task's compiled form and, for a user's own (kind USER), its rows' adapter address."""
    form = task.compiled_form(slots)
    if form is None:
        raise NotCompilableError(
            f"task {task.name!r} ({type(task).__name__}) has no compiled form: give it compiled_form() and a "
            "compiled rows function (docs: Extending softprio)"
        )
    return form, (extension.task_address(type(task)) if form.kind == USER else 0)


def _function_form(fn: GlobalFunction, slots: SceneSlots, external: list) -> tuple[CompiledForm, int]:
    """A global function's compiled form and its value's adapter address (a user's own); one
    without a compiled form is appended to ``external`` and evaluated in Python each tick."""
    form = fn.compiled_form(slots)
    if form is None:
        external.append(fn)
        return CompiledForm(kernel.EXTERNAL, 0, len(external) - 1), 0
    return form, (extension.function_address(type(fn)) if form.kind == USER else 0)


class CompiledController:
    """Same ``tick(q, v, scene) -> TickOutput`` as the wrapped controller, compiled."""

    implementation = "compiled"

    @property
    def tasks(self) -> list:
        """The reference controller's tasks: assign their live parameters here (or there)."""
        return self.reference.tasks

    @property
    def objectives(self) -> list:
        """The reference controller's objectives (live weights)."""
        return self.reference.objectives

    @property
    def constraints(self) -> list:
        """The reference controller's constraints (live bounds, gains, safety distances)."""
        return self.reference.constraints

    def __init__(self, controller: Controller, scene: Scene) -> None:
        """``controller``: the :class:`~softprio.controller.SoftPriorityController` to compile."""
        self.reference = controller
        ctrl = controller
        tuner = ctrl.tuner
        if isinstance(tuner, QPTuner):
            changed = [m for m in ("solve", "quadratic", "smoothing_weights", "hessian_and_gradient")
                       if getattr(type(tuner), m) is not getattr(QPTuner, m)]  # fmt: skip
            if changed:  # the kernel builds QPTuner's own QP: a subclass's changes would be ignored
                raise NotCompilableError(f"tuner {type(tuner).__name__} overrides {', '.join(changed)}")
            if not tuner.native_daqp:
                why = f"QP solver {tuner.solver!r}" if tuner.solver != "daqp" else "a QP backend of its own"
                raise NotCompilableError(f"{why}: the compiled path calls DAQP natively")
        elif not getattr(tuner, "compiled_ok", False):
            raise NotCompilableError(f"tuner {type(tuner).__name__} has no compiled implementation")
        ctrl.bind(scene)
        robot = ctrl.robot
        self.robot, self.tuner, self.dt = robot, tuner, ctrl.dt
        self.level = 1 if ctrl.motion_level == "velocity" else 0
        self.torque = ctrl.level == "torque"
        self.targets, self.obstacles = list(scene.targets), list(scene.obstacles)
        nv, n_tasks = robot.nv, len(ctrl.tasks)
        #: Sliding columns (after the task columns) and the escape authority, as the reference's.
        self.slide_idx = np.asarray(ctrl.sliding, dtype=np.int64)
        self._ranks = ctrl.column_ranks
        ns = self.slide_idx.size
        nt = n_tasks + ns
        self.escape = ctrl.escape
        #: The reference's stall recovery (shared: one state, whichever path ticks), and the
        #: (w, q_g) the kernel reads each tick.
        self.recovery = ctrl.recovery
        self._rec = ctrl.recovery.goal if ctrl.recovery is not None else np.zeros(1 + nv)
        slots = SceneSlots(robot, self.targets, self.obstacles)
        task_forms = [_task_form(task, slots) for task in ctrl.tasks]
        #: Per task, (kind, frame, index, axis, address) and its floats (layout.task_floats).
        self.task_i = np.array([layout.form_ints(f, a) for f, a in task_forms], dtype=np.int64).reshape(-1, INTS)
        self._tpar = [layout.task_floats(t, f) for t, (f, _) in zip(ctrl.tasks, task_forms, strict=True)]
        #: Per task, whether it is in the hierarchy (hierarchy columns; all 0 otherwise), and the
        #: address of the hierarchy columns' adapter (0: the tasks' own columns).
        self.in_hierarchy = np.zeros(n_tasks, dtype=np.int64)
        self.hierarchy = 0
        #: Constrained hierarchy columns: the kernel stops after the rows (stage 1), the cascade
        #: (softprio.fast.constrained) replaces the columns, the kernel finishes (stage 2).
        self.constrained = ctrl.columns_rule == "constrained"
        if ctrl.columns_rule in ("hierarchy", "constrained"):
            for i, (task, (form, _)) in enumerate(zip(ctrl.tasks, task_forms, strict=True)):
                if task.in_hierarchy and form.kind == USER:
                    raise NotCompilableError(f"{ctrl.columns_rule} columns with task {task.name!r} of a user's own "
                                             "kind: its Jacobian is not known to the compiled tick")  # fmt: skip
                self.in_hierarchy[i] = int(task.in_hierarchy)
            # −1: the kernel keeps the Jacobians but calls no adapter (the cascade runs between its stages).
            self.hierarchy = -1 if self.constrained else extension.hierarchy_address()
        #: Posture tasks' references within their floats, moved by whole turns on continuous joints.
        self._posture_refs = [i for i, t in enumerate(ctrl.tasks) if isinstance(t, PostureTask)]
        no, nc = len(ctrl.objectives), len(ctrl.constraints)
        external: list[GlobalFunction] = []
        fun_forms = [_function_form(o.function, slots, external) for o in ctrl.objectives]
        self.obj_f = np.array([(o.weight, *((0.0, 0.0) if o.function.lowest is None else (o.function.lowest, 1.0)),
                                o.tolerance) for o in ctrl.objectives], dtype=float).reshape(no, 4)  # fmt: skip
        ext_constraints: dict[int, object] = {}
        ext_rows: dict[int, int] = {}
        for j, c in enumerate(ctrl.constraints):
            form, address = _function_form(c.function, slots, external)
            if form.kind == kernel.EXTERNAL:
                ext_constraints[form.index] = c
                ext_rows[form.index] = j
            elif c.activation is not None:
                raise NotCompilableError(
                    f"constraint {c.function.name!r}: an activation margin is compiled for Python-evaluated "
                    "functions (collision clearances) only"
                )
            fun_forms.append((form, address))
        self.con_f = np.array([(c.gain, c.bound, float(c.kind == "equality"), c.inflation) for c in ctrl.constraints],
                              dtype=float).reshape(nc, 4)  # fmt: skip
        self.fun_i = np.array([layout.form_ints(f, a) for f, a in fun_forms], dtype=np.int64).reshape(-1, INTS)
        self._fpar = [np.asarray(f.floats, dtype=float).ravel() for f, _ in fun_forms]
        #: Functions evaluated in Python each tick (collision distances, user functions), with the
        #: constraint each belongs to (None for objectives); their rows of ``ext`` feed the kernel.
        self.external = [(fn, ext_constraints.get(i)) for i, fn in enumerate(external)]
        self.ext = np.zeros((len(external), kernel.EXT_HEAD + nv))
        #: Per ext row, this tick's tightening (Evaluation.tightening) and its constraint's index;
        #: the kernel sees it as extra inflation (a slot of the packed constants, set per tick).
        self._ext_tight = np.zeros(len(external))
        self._tight_rows = np.array(sorted(ext_rows), dtype=np.int64)
        self._tight_constraints = np.array([ext_rows[r] for r in sorted(ext_rows)], dtype=np.int64)
        self._tightens = any(getattr(fn, "separation_time", 0.0) > 0 for fn in external)
        #: True when some external function reads the robot's per-frame buffers, which the
        #: compiled kinematics pass does not fill (a second, full pass per tick then).
        self._update_robot = any(not getattr(fn, "reads_data_only", False) for fn in external)
        self._external_scene: Scene | None = None
        self._batches = self._collision_batches()
        lim = ctrl.limits
        self.lim_flags = np.array([lim.position, lim.velocity, lim.acceleration, lim.viability], dtype=np.int64)
        _, _, _, lim_names = joint_limit_rows(
            np.zeros((nv, n_tasks)), np.zeros(nv), np.zeros(nv), robot.limits, ctrl.dt, ctrl.motion_level, lim
        )
        #: First row of the effort-limit block (torque level), after the kernel's rows.
        self._tau_row = nc + len(lim_names)
        if self.torque:
            lim_names = lim_names + [f"tau[{j}]" for j in range(nv)]
        self.row_names = [c.function.name for c in ctrl.constraints] + lim_names
        m = len(self.row_names)
        self.slack_weights = np.concatenate(
            [np.ones(nc), [ACC_SLACK_WEIGHT if n.startswith("acc") else 1.0 for n in lim_names]]
        )
        self.sense = np.zeros(nt + m, dtype=np.int32)
        self.sense[nt : nt + nc][self.con_f[:, 2] != 0] = 5
        if isinstance(tuner, QPTuner):
            self.q_rule = {"adaptive": 0, "fixed": 1, "priority": 2}[tuner.q_rule]
            self.q_fixed, self.smoothing = tuner.q_fixed, tuner.smoothing
            self.relative = float(tuner.smoothing_rule == "relative")
            self.priority = (tuner.priority_weight, tuner.priority_decay)
        else:
            self.q_rule, self.q_fixed, self.smoothing, self.relative = 1, 1.0, 0.0, 0.0
            self.priority = (1.0, 1.0)
        self.U = np.zeros((nv, nt))
        self.cost = np.zeros(nt)
        self.A = np.zeros((m, nt))
        self.bl, self.bu = np.zeros(nt + m), np.zeros(nt + m)
        self.H, self.f = np.zeros((nt, nt)), np.zeros(nt)
        self.obj_out, self.con_out = np.zeros((no, 2)), np.zeros((nc, 2))
        # Two scene buffers: the tick loads into `_fresh`; once it is known to be finite the
        # buffers swap, so `_valid` always holds the last finite scene without a copy.
        self._fresh = (np.zeros((len(self.targets), 6)), np.zeros((len(self.obstacles), 6)))
        self._valid = (np.zeros((len(self.targets), 6)), np.zeros((len(self.obstacles), 6)))
        # Per buffer, (is target, name, position row, velocity row) views: writing through a
        # prepared view is ~3x cheaper than a 2-D slice assignment.
        self._slots = {id(buf[0]): self._scene_slots(buf) for buf in (self._fresh, self._valid)}
        #: Per scene buffer, the read-only scene it holds (None: load the next scene into it).
        self._holds: dict[int, Scene | None] = {}
        self.G, self.cgrad = np.zeros((m, nv)), np.zeros((nc, nv))
        self.alpha = np.ones(nt)
        self._have_scene = False
        self.scene_fallbacks = 0
        #: Ticks per tuner status: the reference controller's own dict (one count, whichever path ticks).
        self.status_counts: dict[str, int] = ctrl.status_counts
        self.task_names = ctrl.task_names
        self.weight_names = ctrl.weight_names
        # Kinematics: Pinocchio's world-frame joint Jacobians (views into data, updated in
        # place by computeJointJacobiansTimeVariation) and each tracked frame's placement.
        model, data = robot.model, robot.data
        self._model, self._data = model, data
        self._frame_ids = robot.tracked_frame_ids
        nf = len(self._frame_ids)
        self.frame_h = np.zeros((nf, 4, 4))
        self.support = np.zeros((nf, nv))
        for k, fid in enumerate(self._frame_ids):
            for jid in model.supports[model.frames[fid].parentJoint][1:]:
                self.support[k, model.joints[jid].idx_v] = 1.0
        self.pos, self.rot = np.zeros((nf, 3)), np.zeros((nf, 3, 3))
        self.jac, self.vel, self.drift = np.zeros((nf, 6, nv)), np.zeros((nf, 6)), np.zeros((nf, 6))
        self._pack(nt, nv, no, nc, nf, m)
        robot.share_frame_buffers(self.pos, self.rot, self.jac, self.vel, self.drift)
        self._kinematics(pin.neutral(model), np.zeros(nv))
        self._jw, self._djw = data.J, data.dJ
        lim = robot.limits
        self._lim = (lim.q_min, lim.q_max, lim.v_max, lim.a_max)
        self._tau_max = lim.tau_max.copy()
        #: The model's viscous joint damping [N·m·s/rad], a view (a later change shows here too).
        self._damping = model.damping
        # DAQP's C entry point on the buffers above where its layout is verified, else daqp.solve.
        lib = daqp_native.load() if isinstance(tuner, QPTuner) else None
        self._native = (
            daqp_native.NativeQP(lib, self.H, self.f, self.A, self.bu, self.bl, self.sense) if lib is not None else None
        )
        #: The infeasible ticks' QPs (escape, relaxed) through the same C entry point, or the tuner's own.
        self._native_backend = daqp_native.NativeBackend(lib) if lib is not None else None
        #: How the QP is solved: ``"daqp C API"`` or ``"daqp.solve"``.
        self.qp_path = "daqp C API" if self._native is not None else "daqp.solve"
        if self.constrained:
            self._cascade_buffers(lib, nv)
        #: Set when a parameter of an encoded object is assigned (softprio.params); a tick then re-encodes.
        self._changed = params.Changed()
        owners = [*ctrl.tasks, *ctrl.objectives, *ctrl.constraints, tuner]
        owners += [x.function for x in (*ctrl.objectives, *ctrl.constraints)]
        for owner in owners:
            if isinstance(owner, params.LiveParameters):
                owner.watch(self._changed)
        #: Re-encodings made because a live parameter changed.
        self.refreshes = getattr(self, "refreshes", 0)
        if not getattr(self, "_primed", False):  # once per controller, not on each refresh
            self._primed = True
            self._prime(scene)

    def _prime(self, scene: Scene) -> None:
        """One throwaway tick at the neutral configuration, so that the first real tick does not
        pay for loading Numba's cached machine code (0.1-0.5 s in a new process), compiling the
        DAQP entry points or coal's first queries: a controller is ready when it is built. Every
        state the tick touches is restored (weights, scene buffers, counters, the reference's α)."""
        fresh, valid = self._fresh, self._valid
        saved = ([b.copy() for b in fresh], [b.copy() for b in valid], self.alpha.copy(), self.reference.alpha.copy())
        state = (self._have_scene, self.scene_fallbacks, dict(self.status_counts), self._external_scene)
        counts, cascade = self.status_counts, dict(self.reference.cascade_counts)
        marker = cache.marker_path()
        # Under ``softprio compile`` the command reports the compile itself, once.
        first = marker is not None and not marker.exists() and not cache.compiling()
        if first:  # Numba compiles now (tens of seconds); say so rather than hang silently
            print("softprio: compiling the control tick, once per installation ('softprio compile' does it ahead)...",
                  file=sys.stderr, flush=True)  # fmt: skip
        start = time.perf_counter()
        recovery, self.recovery = self.recovery, None  # the throwaway tick is not observed
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            try:
                self.tick(pin.neutral(self._model), np.zeros(self.robot.nv), scene)
            except SoftprioError:  # e.g. a first scene that is not finite: the real tick will say so
                pass
            finally:
                self.recovery = recovery
            self._prime_infeasible()
        self._fresh, self._valid = fresh, valid
        for buffers, copies in ((fresh, saved[0]), (valid, saved[1])):
            for b, c in zip(buffers, copies, strict=True):
                b[:] = c
        self._holds.clear()
        self.alpha, self.reference.alpha = saved[2], saved[3]
        self._have_scene, self.scene_fallbacks, _, self._external_scene = state
        counts.clear()
        counts.update(state[2])  # in place: the dict is shared with the reference controller
        self.reference.cascade_counts.clear()
        self.reference.cascade_counts.update(cascade)
        if first:
            print(f"softprio: compiled in {time.perf_counter() - start:.1f} s (cached for later runs)",
                  file=sys.stderr, flush=True)  # fmt: skip
            marker.touch()

    def _prime_infeasible(self) -> None:
        """An infeasible problem of this controller's shapes through the tuner's escape and
        relaxation (a row no weight can meet, that δ cannot either), so that the first real
        infeasible tick finds its compiled builders loaded and its native QPs made."""
        if not isinstance(self.tuner, QPTuner):
            return
        nv, nt = self.U.shape
        m = self.A.shape[0]
        A = np.zeros((m, nt))
        A[0, 0] = 1.0
        lower, upper = np.full(m, -np.inf), np.full(m, np.inf)
        lower[0] = upper[0] = 2.0  # α₀ = 2 is out of [0, 1]
        problem = WeightProblem(
            np.zeros(nt), A, lower, upper, self.row_names, np.ones(nt), self.U.copy(), self.slack_weights,
            joint_rows=np.zeros((m, nv)) if self.escape else None,
            escape_metric=(lambda: np.eye(nv)) if self.escape else None,
            ranks=self.reference.column_ranks,
        )  # fmt: skip
        self.tuner.solve_infeasible(problem, 0.0, 0, self._native_backend)

    def _apply_inflations(self) -> None:
        """Constraints' new inflations into the packed constants, in place (a refresh re-encodes
        everything, about a millisecond)."""
        index = self._constraint_index
        for c in self._changed.in_place:
            j = index[id(c)]
            self.con_f[j, 3] = self._inflation[j] = c.inflation
            # With a tightening row, the tick adds this tick's tightening to the slot itself.
            self._cf[self._inflation_slots[j]] = c.inflation
        self._changed.in_place.clear()

    def refresh(self, scene: Scene) -> None:
        """Re-read every parameter from the reference objects (tasks' gains and references,
        objectives' weights, constraints' bounds, gains and inflations, the tuner's settings),
        keeping the current weights and the last valid scene. A tick does this by itself when a
        live parameter of an encoded object was assigned (:mod:`softprio.params`); call it after
        changes the flags cannot see (a task list or tuner swapped). Targets and obstacles move through the
        measured scene and need no refresh."""
        alpha, valid, have = self.alpha, self._valid, self._have_scene
        fallbacks, counts, refreshes = self.scene_fallbacks, self.status_counts, self.refreshes
        self.__init__(self.reference, scene)  # type: ignore[misc]
        self.refreshes = refreshes + 1
        if alpha.shape == self.alpha.shape:
            self.alpha[:] = alpha
        for new, old in zip(self._valid, valid, strict=True):
            new[:] = old
        self._have_scene, self.scene_fallbacks, self.status_counts = have, fallbacks, counts

    def _pack(self, nt: int, nv: int, no: int, nc: int, nf: int, m: int) -> None:
        """Copy the encodings into the flat arrays of :func:`kernel.tick_packed` and re-point
        every buffer at its block, so Python and the kernel share the same memory."""
        lim = self.robot.limits
        ns, safety = self.slide_idx.size, self.reference.safety
        tpar_o = layout.offsets([p.size for p in self._tpar])
        fpar_o = layout.offsets([p.size for p in self._fpar])
        scalars = [self.dt, self.q_fixed, self.smoothing, safety.slide_activation, safety.slide_circulation,
                   self.relative, *self.priority, PRIORITY_RIDGE, HIERARCHY_DAMPING]  # fmt: skip
        self._ci, self._cf, self._work, of, off = layout.pack(
            [self.level, self.q_rule, nt, nv, no, nc, nf, m, ns, self.hierarchy],
            [self.task_i, tpar_o, self.fun_i, fpar_o, self.lim_flags, self._placement_addresses(), self.slide_idx,
             self.in_hierarchy],
            [scalars, np.concatenate([[], *self._tpar]), np.concatenate([[], *self._fpar]), self.obj_f, self.con_f,
             self.support, np.concatenate([lim.q_min, lim.q_max, lim.v_max, lim.a_max]), self.reference.circulation],
            layout.work_sizes(nt, nv, no, nc, nf, m, len(self.in_hierarchy) if self.hierarchy else 0),
        )  # fmt: skip
        #: Where each constraint's inflation sits in the packed constants, and its own value.
        self._inflation_slots = of[layout.F_CON] + 4 * np.arange(nc, dtype=np.int64) + 3
        self._inflation = self.con_f[:, 3].copy()
        self._constraint_index = {id(c): j for j, c in enumerate(self.reference.constraints)}
        assert np.array_equal(self._cf[self._inflation_slots], self._inflation)
        #: The posture references in cf (views), and the references as the tasks give them.
        base = of[layout.F_TPAR]
        self._cf_post_ref = [(self._cf[base + tpar_o[i] + TASK_HEAD : base + tpar_o[i] + TASK_HEAD + nv],
                              self._tpar[i][TASK_HEAD : TASK_HEAD + nv]) for i in self._posture_refs]  # fmt: skip
        self._continuous = self.robot.continuous
        self._shapes = ((self.robot.nq,), (nv,))
        names = ["U", "cost", "A", "bl", "bu", "H", "f", "obj_out", "con_out", "frame_h", "pos", "rot", "jac",
                 "vel", "drift", "G", "cgrad"]  # fmt: skip
        for k, name in enumerate(names):
            shape = getattr(self, name).shape
            setattr(self, name, self._work[off[k] : off[k + 1]].reshape(shape))
        #: The tasks' Jacobians the kernel keeps for hierarchy columns, and their row counts (floats).
        self._h_m = self._work[off[layout.W_HROWS] : off[layout.W_HROWS + 1]]
        self._h_jac = self._work[off[layout.W_HJAC] : off[layout.W_HJAC + 1]].reshape(
            (self._h_m.size, layout.hierarchy_rows(nv) if self._h_m.size else 0, nv))  # fmt: skip

    def _cascade_buffers(self, lib: object, nv: int) -> None:
        """The native QPs of the constrained columns' cascade: a level over z (nv) with the
        kinematic rows (the effort rows of torque level are the weight QP's alone, as on the
        reference path), and the widening problem over (x, slack)."""
        if lib is None:
            raise NotCompilableError("constrained hierarchy columns on the compiled tick need DAQP's C entry point")
        m = self._tau_row

        def native(n: int, rows: int) -> tuple:
            H, f, A = np.zeros((n, n)), np.zeros(n), np.zeros((rows, n))
            bu, bl, sense = np.zeros(n + rows), np.zeros(n + rows), np.zeros(n + rows, dtype=np.int32)
            qp = daqp_native.NativeQP(lib, H, f, A, bu, bl, sense)
            return qp, (qp.addresses, H, f, A, bu, bl, sense, qp.x, qp.flag_iter)

        (self._level_qp, self._level), (self._wide_qp, self._wide) = native(nv, m), native(nv + m, 2 * m)
        #: Per constraint row of the cascade, its slack weight; the loosening is set per tick.
        self._cascade_slack = np.ascontiguousarray(self.slack_weights[:m])
        self._cascade_loosening = np.zeros(m)

    def _cascade(self) -> None:
        """Replace the tasks' columns by the constrained hierarchy columns (stage 1 has written
        the own columns, their Jacobians and the rows) and count how the first level met the rows."""
        m = self._tau_row
        loosening = self._cascade_loosening
        if self._tightens:
            loosening[:] = 0.0
            tight = np.zeros(len(self.reference.constraints))
            tight[self._tight_constraints] = self._ext_tight[self._tight_rows]
            loosening[: tight.size] = self.con_f[:, 0] * tight
        nt = self.U.shape[1]
        code = constrained.constrained_columns(
            self.U, self._h_jac, self._h_m.astype(np.int64), self.G[:m], self.bl[nt : nt + m], self.bu[nt : nt + m],
            loosening, self._cascade_slack, HIERARCHY_DAMPING, ROW_MARGIN, CASCADE_SLACK_WEIGHT, WIDENING_RIDGE,
            self._level, self._wide,
        )  # fmt: skip
        status = constrained.STATUSES[code]
        counts = self.reference.cascade_counts
        counts[status] = counts.get(status, 0) + 1

    def _placement_addresses(self) -> np.ndarray:
        """(nf, 2) addresses of the rotation and translation of each tracked frame's
        ``data.oMf`` entry, which the kernel reads in place; checked against Pinocchio."""
        placements = self._data.oMf
        out = np.array(
            [(placements[f].rotation.ctypes.data, placements[f].translation.ctypes.data) for f in self._frame_ids],
            dtype=np.int64,
        ).reshape(-1, 2)
        lo, hi = self._model.lowerPositionLimit, self._model.upperPositionLimit
        q = np.where(np.isfinite(lo) & np.isfinite(hi), lo + 0.37 * (hi - lo), 0.37)  # a generic posture
        if self._model.nq != self._model.nv:
            q = pin.normalize(self._model, q)
        pin.framesForwardKinematics(self._model, self._data, q)
        got = np.zeros((len(self._frame_ids), 4, 4))
        read_placements(out, got)
        for h, fid in zip(got, self._frame_ids, strict=True):
            if not np.array_equal(h, placements[fid].homogeneous):
                raise NotCompilableError("cannot read Pinocchio's frame placements in place on this build")
        return out

    def _scene_slots(self, buffers: tuple[np.ndarray, np.ndarray]) -> list[tuple[bool, str, np.ndarray, np.ndarray]]:
        tgt, obs = buffers
        return [(True, n, tgt[i, :3], tgt[i, 3:]) for i, n in enumerate(self.targets)] + [
            (False, n, obs[i, :3], obs[i, 3:]) for i, n in enumerate(self.obstacles)
        ]

    def _kinematics(self, q: np.ndarray, v: np.ndarray) -> None:
        m, d = self._model, self._data
        pin.computeJointJacobiansTimeVariation(m, d, q, v)
        pin.updateFramePlacements(m, d)  # the kernel reads them in place (read_placements)
        self.robot.stamp += 1

    def _load_scene(self, scene: Scene) -> None:
        key = id(self._fresh[0])
        holds = self._holds
        if scene.read_only and holds.get(key) is scene:  # a read-only scene loaded before: same content
            return
        holds[key] = None
        targets, obstacles = scene.targets, scene.obstacles
        try:
            for is_target, name, pos, vel in self._slots[key]:
                p, v = targets[name] if is_target else obstacles[name]
                pos[:] = p
                vel[:] = v
        except (KeyError, ValueError, TypeError) as exc:
            scene.check(*self.reference.scene_names)  # names what is missing or malformed
            raise MeasurementError(f"the measured scene could not be read: {exc}") from exc
        if scene.read_only:
            holds[key] = scene

    def _run_kernel(self, q: np.ndarray, v: np.ndarray, scene: tuple[np.ndarray, np.ndarray]) -> int:
        args = (q, v, self._jw, self._djw, scene[0], scene[1], self.ext, self._rec, self.alpha, self._ci, self._cf,
                self._work)  # fmt: skip
        if not self.constrained:
            return kernel.tick_packed(*args, 0)
        code = kernel.tick_packed(*args, 1)
        if code != kernel.OK:
            return code
        self._cascade()
        return kernel.tick_packed(*args, 2)

    def _collision_batches(self) -> list[tuple]:
        """Collision-clearance constraints grouped per collision model, to be evaluated in one
        call (:meth:`CollisionModel.evaluate_pairs`): (model, ext rows (a slice when
        contiguous), pair indices, the obstacles measured, each row's obstacle among them (the
        last slot, at rest, for self-collision rows), floors (:attr:`Constraint.floor`), separation
        times [s], the obstacles' rows in the scene buffer and their geometry indices)."""
        from softprio.objectives import CollisionClearance, SelfCollisionClearance

        groups: dict[int, list] = {}
        for row, (fn, con) in enumerate(self.external):
            if con is not None and isinstance(fn, CollisionClearance | SelfCollisionClearance):
                groups.setdefault(id(fn.model), []).append((row, fn, con))
        out = []
        for items in groups.values():
            rows = np.array([r for r, _, _ in items], dtype=np.int64)
            if (np.diff(rows) == 1).all():
                rows = slice(int(rows[0]), int(rows[-1]) + 1)
            pairs = np.array([fn.pair for _, fn, _ in items], dtype=np.int64)
            names = [getattr(fn, "obstacle", None) for _, fn, _ in items]
            used = sorted({n for n in names if n is not None})
            slot = np.array([len(used) if n is None else used.index(n) for n in names], dtype=np.int64)
            floors = np.array([c.floor for _, _, c in items])
            separation = np.array([getattr(fn, "separation_time", 0.0) for _, fn, _ in items])
            model = items[0][1].model
            # Where each measured obstacle sits in the tick's loaded scene buffer, and in the model.
            slots = np.array([self.obstacles.index(n) for n in used], dtype=np.int64)
            # Per-tick buffers (measured obstacles, each row's obstacle velocity) and, for rows in
            # one run, the views of ext that evaluate_pairs writes in place: made once.
            buffers = np.zeros((len(used) + 1, 6)), np.zeros((len(pairs), 3))
            views = None
            if isinstance(rows, slice):
                views = (self.ext[rows, 0], self.ext[rows, kernel.EXT_HEAD :], self.ext[rows, 1], self._ext_tight[rows])
            out.append((model, rows, pairs, used, slot, floors, separation, slots, model.obstacle_indices(used),
                        buffers, views))  # fmt: skip
        batched = {r for _, rows, *_ in out for r in np.arange(len(self.external))[rows].tolist()}
        #: External rows outside every batch (user functions), evaluated one by one.
        self._unbatched = [r for r in range(len(self.external)) if r not in batched]
        return out

    def _evaluate_batches(self, scene: Scene, loaded: bool) -> list[int]:
        """Fill the ext rows of every collision batch; returns the rows left to the
        per-function path (a batch with an obstacle beyond FAR, which that path handles).
        ``loaded``: ``scene`` is the one in the tick's scene buffer (read from there)."""
        left: list[int] = []
        ext = self.ext
        for model, rows, pairs, used, slot, floors, separation, slots, indices, buffers, views in self._batches:
            measured, velocities = buffers
            source, at = self._fresh[1], slots  # the loaded scene buffer, else the scene by name
            if not loaded:
                source = np.array([np.concatenate(scene.obstacles[name]) for name in used]).reshape(-1, 6)
                at = np.arange(len(used), dtype=np.int64)
            # One compiled call: gather, check, hand the centres to the model.
            reach = inputs.gather_obstacles(source, at, slot, measured, velocities, model.obstacle_centres(), indices,
                                            FAR)  # fmt: skip
            if not reach <= FAR:
                left += np.arange(len(self.external))[rows].tolist()
                continue
            centres: dict[str, np.ndarray] = {}  # set just above
            # Rows below their floor come back with zero gradient and rate (evaluate_pairs).
            if views is not None:  # written in place through views of ext
                value, _, _, tight = model.evaluate_pairs(pairs, centres, velocities, floors, separation, out=views)
            else:
                value, grad, rate, tight = model.evaluate_pairs(pairs, centres, velocities, floors, separation)
                ext[rows, 0], ext[rows, 1], ext[rows, kernel.EXT_HEAD :] = value, rate, grad
                self._ext_tight[rows] = tight
            ext[rows, 2] = value + tight >= floors
        return left

    def _evaluate_external(self, q: np.ndarray, v: np.ndarray, scene: Scene, loaded: bool = False) -> None:
        """Rows of ``ext`` for the Python-evaluated functions, in the scene the reference
        would use (the last finite one when this one is not); ``loaded``: ``scene`` was just
        loaded into the tick's scene buffer."""
        # The loaded buffers hold the whole scene when it names exactly the controller's points
        # (a compiled check instead of Scene.is_finite's ≈ 10 µs).
        whole = loaded and len(scene.targets) == len(self.targets) and len(scene.obstacles) == len(self.obstacles)
        if inputs.all_finite(*self._fresh, *self._fresh) if whole else scene.is_finite():
            self._external_scene = scene
        elif self._external_scene is None:
            return  # the kernel reports the bad first scene
        else:
            loaded = False  # the last finite scene is not the loaded one
        if self._update_robot:
            self.robot.update(q, v)
        scene = self._external_scene
        rows = self._unbatched + self._evaluate_batches(scene, loaded) if self._batches else range(len(self.external))
        for row in rows:
            fn, con = self.external[row]
            out = self.ext[row]
            ev = fn.evaluate(self.robot, scene) if con is None else con.evaluate(self.robot, scene)
            out[0], out[1] = ev.value, ev.rate
            self._ext_tight[row] = ev.tightening
            if con is None:
                out[2] = fn.error(self.robot, scene)
                out[kernel.EXT_HEAD :] = ev.gradient
            elif not con.active(ev.value, ev.tightening):  # out of the QP, as the reference's row
                out[1] = out[2] = 0.0
                out[kernel.EXT_HEAD :] = 0.0
            else:
                out[2] = 1.0
                out[kernel.EXT_HEAD :] = ev.gradient
        if self._tightens:
            rows, cons = self._tight_rows, self._tight_constraints
            self._cf[self._inflation_slots[cons]] = self._inflation[cons] + self._ext_tight[rows]

    def tick(self, q: np.ndarray, v: np.ndarray, scene: Scene) -> TickOutput:
        """Compute the command, exactly as :meth:`SoftPriorityController.tick` would."""
        start = time.perf_counter()
        q = np.ascontiguousarray(q, dtype=float)
        v = np.ascontiguousarray(v, dtype=float)
        if q.shape != self._shapes[0] or v.shape != self._shapes[1]:
            check_joint_state(self.robot, q, v)  # raises, naming the sizes
        if self._continuous.size:  # non-finite states the kernel reports itself (BAD_STATE)
            check_unit_circle(self.robot, q)
        self._q = q
        self.robot.q[:], self.robot.v[:] = q, v  # the robot shows this tick's state, as after the reference tick
        if self._changed.value:
            self.refresh(scene)
        elif self._changed.in_place:
            self._apply_inflations()
        scene = self.reference.held_targets(scene)
        self._load_scene(scene)
        self._kinematics(q, v)
        if self.external:
            self._evaluate_external(q, v, scene, loaded=True)
        qk = q
        if self._continuous.size:  # the kernel works on joint positions (nv)
            qk = self._joint_positions(q)
        code = self._run_kernel(qk, v, self._fresh)
        fallback = code == kernel.BAD_SCENE
        if code == kernel.BAD_STATE:
            return self.reference.reference_tick(q, v, scene)  # raises the reference's named error
        if fallback:
            if not self._have_scene:
                raise MeasurementError("the first measured scene is not finite (NaN or inf)")
            self.scene_fallbacks += 1
            self._run_kernel(qk, v, self._valid)
        else:
            self._fresh, self._valid = self._valid, self._fresh
        self._have_scene = True
        if self.torque:
            self._torque_rows(q, v)
        result, command = self._solve()
        self.alpha = result.alpha
        if result.correction is not None:
            command += result.correction
        if not inputs.all_finite(command, result.alpha, command, result.alpha):  # one compiled call (≈ 6 µs less)
            # The reference's fallback or named error; its weights become this path's too, so
            # the next tick starts from the same α as the reference's would.
            self.alpha = self.reference.alpha.copy()
            out = self.reference.reference_tick(q, v, scene)
            self.alpha = out.alpha.copy()
            return out
        acceleration = command
        if self.torque:  # τ = M q̈* + h with this tick's M and h (the effort rows' own)
            command = torque.inverse_dynamics(self._mass, acceleration, self._bias)
        obj, con = self.obj_out.T.copy(), self.con_out.T.copy()
        if not self.status_counts:
            warn_if_start_violates(self.row_names[: con.shape[1]], con[1], [c.kind for c in self.reference.constraints])
        note_status(self.status_counts, result.status, "CompiledController")
        out = TickOutput(
            command, result.alpha.copy(), result, obj[0], obj[1], con[0], con[1], fallback,
            time.perf_counter() - start, acceleration, result.correction,
        )  # fmt: skip
        if self.recovery is not None:  # as the reference's tick: after its time, between ticks
            out.recovering = self.recovery.active
            self.recovery.observe(qk, obj[1], scene)
        return out

    def phases(self) -> dict[str, Callable]:
        """The tick's phases as separately callable steps, in the order a tick runs them (for
        benchmarks): ``kinematics(q, v)``, ``external(q, v, scene)`` (the Python-evaluated
        functions), ``kernel(q, v)`` (on the last valid scene) and ``solve()``."""
        return {
            "kinematics": self._kinematics,
            "external": self._evaluate_external,
            "kernel": lambda q, v: self._run_kernel(q, v, self._valid),
            "solve": self._solve,
        }

    def _joint_positions(self, q: np.ndarray) -> np.ndarray:
        """Joint positions (nv) of q for the kernel, and the posture references of the
        continuous joints moved by whole turns to within π of them, so that the kernel's
        e = q − q* is the short way round (the reference path takes pin.difference)."""
        qk = self.robot.joint_positions(q)
        c = self._continuous
        for packed, ref in self._cf_post_ref:
            packed[c] = ref[c] + 2.0 * np.pi * np.round((qk[c] - ref[c]) / (2.0 * np.pi))
        return qk

    def _torque_rows(self, q: np.ndarray, v: np.ndarray) -> None:
        """−τ_max − h ≤ M U α ≤ τ_max − h, as the reference's torque_rows (runs after the
        kernel, which has consumed this tick's Jacobians)."""
        m, d = self._model, self._data
        self._mass = pin.crba(m, d, q)
        self._bias = np.empty(v.size)  # a new h per tick: a caller may keep the last one
        torque.torque_rows(self._mass, pin.nonLinearEffects(m, d, q, v), self._damping, v, self.U, self._tau_max,
                           self.A, self.G, self.bl, self.bu, self._tau_row, self.U.shape[1], self._bias)  # fmt: skip

    def _solve(self) -> tuple[TuningResult, np.ndarray]:
        """The tuner's result and the command U α."""
        if not isinstance(self.tuner, QPTuner):  # fixed or scheduled weights: no QP to solve
            result = self.tuner.solve(self._problem())
            return result, self.U @ result.alpha
        t0 = time.perf_counter()
        if self._native is not None:
            nv, nt = self.U.shape
            alpha, command = np.empty(nt), np.empty(nv)
            flag, iterations = self._native.solve_and_mix(self.U, alpha, command)
            elapsed = time.perf_counter() - t0
            if flag in (1, 2):
                return TuningResult(alpha, "optimal", 0.0, elapsed, iterations), command
            x = self._native.x
        else:
            x, _, flag, info = daqp.solve(self.H, self.f, self.A, self.bu, self.bl, self.sense)
            iterations = info["iterations"]
        elapsed = time.perf_counter() - t0
        if flag in (1, 2):
            result = TuningResult(np.empty(x.size), "optimal", 0.0, elapsed, iterations)
        else:  # the reference tuner's escape / relaxation, without solving the failed QP again
            result = self.tuner.solve_infeasible(self._problem(), elapsed, iterations, self._native_backend)
            x = result.alpha
        command = np.empty(self.U.shape[0])
        kernel.finish(x, self.U, result.alpha, command)
        return result, command

    def _problem(self) -> WeightProblem:
        nt = self.U.shape[1]
        lower, upper = self.bl[nt:].copy(), self.bu[nt:].copy()
        lower[lower <= -kernel.BIG] = -np.inf
        upper[upper >= kernel.BIG] = np.inf
        loosening = None
        if self._tightens:
            tight = np.zeros(len(self.reference.constraints))
            tight[self._tight_constraints] = self._ext_tight[self._tight_rows]
            if tight.any():
                loosening = np.zeros(upper.size)
                loosening[: tight.size] = self.con_f[:, 0] * tight
        return WeightProblem(
            self.cost.copy(), self.A.copy(), lower, upper, self.row_names, self.alpha.copy(),
            self.U.copy(), self.slack_weights,
            joint_rows=self.G.copy() if self.escape else None,
            escape_metric=self._escape_metric if self.escape else None,
            loosening=loosening,
            ranks=self._ranks,
        )  # fmt: skip

    def _escape_metric(self) -> np.ndarray:
        """The reference's metric (M by CRBA at this tick's state, or I); only on escape ticks."""
        if self.reference.safety.escape_metric == "identity":
            return np.eye(self.U.shape[0])
        if self.torque:
            return self._mass.copy()
        return pin.crba(self._model, self._data, self._q).copy()


def compile_controller(controller: Controller, scene: Scene) -> CompiledController:
    """The compiled equivalent of ``controller``; :class:`NotCompilableError` says why not."""
    return CompiledController(controller, scene)


def fast_controller(controller: Controller, scene: Scene) -> Controller:
    """The compiled tick where every part of ``controller`` has one, else ``controller`` itself
    with a :class:`~softprio.errors.SoftprioWarning` saying why (the one call to make a Python
    controller fast). The compiled controller is ready when returned (its first tick has been
    run once on a throwaway state) and follows the live parameters of the reference objects
    (:mod:`softprio.params`): assign a gain, weight or safety distance and the next tick uses it."""
    import warnings

    from softprio.errors import SoftprioWarning

    try:
        return CompiledController(controller, scene)
    except NotCompilableError as exc:
        warnings.warn(f"using the reference tick: {exc}", SoftprioWarning, stacklevel=2)
        return controller
