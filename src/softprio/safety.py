"""Safety beyond the span of the task columns: escape authority and sliding columns.

The command of the paper's method is U α with α ∈ [0, 1]ⁿᵗ, so the commands it can reach are
a box image of the task columns. Two things go wrong at constraint boundaries:

- **Infeasible ticks.** When no mixture of the columns moves every protected point away fast
  enough, the α-QP is infeasible and its slack becomes a violation. With ``escape`` on, such a
  tick commands U α + δ instead, with δ ∈ Rⁿᵛ the joint-space correction of least
  ``escape_metric`` norm that satisfies *every* hard row (clearances, equality goals, joint
  position / velocity / acceleration / viability and torque rows); see
  :meth:`softprio.tuners.QPTuner.solve`. δ = 0 exactly on every tick where the α-QP alone is
  feasible (the escape problem is only posed when it is not), and slack enters only when even
  the escape problem is infeasible (then the tick is ``relaxed`` and its violated rows are
  counted by name).

  Metric: ``inertia`` (default) minimises δᵀ M(q) δ, Gauss's least constraint: at acceleration
  and torque level the correction with the least "acceleration energy", i.e. the smallest
  extra torque in M⁻¹ norm, so heavy proximal joints are moved least; at velocity level the
  correction of least kinetic energy. ``identity`` minimises ‖δ‖².

- **Deadlock at a boundary.** When every column points into an active constraint, the best
  mixture is α = 0 and the arm freezes on the boundary. With ``slide`` on, each selected
  objective task i gets a second, *sliding* column: its own column u_i projected onto the
  tangent cone of the active inequality constraints (enforced margin below
  ``slide_activation``, in the constraint's units: metres for clearances),

      s_i = φ · (u_i − G_cᵀ λ*),   λ* = argmin_{λ ≥ 0} ‖G_cᵀ λ − u_i‖²,

  with G_c stacking their ∂g/∂q. By Moreau's decomposition u_i − G_cᵀλ* is the point of the
  cone {d : G_c d ≤ 0} closest to u_i: it keeps every part of u_i that moves along or away
  from the active constraints and removes only the part that pushes into them, so G_c s_i ≤ 0
  and the column slides along the boundary. φ = clip(1 − m_min / activation, 0, 1) fades it in
  as the closest active constraint is approached (m_min its enforced margin). The QP weights it
  like any column (names ``<task>~slide``), so the objectives keep decreasing along the
  boundary instead of stopping. λ* (with a damping ε, unique) is found exactly: here by
  enumerating the active subsets (the readable definition), in the compiled tick by Lawson and
  Hanson's active set (the same point to 1e-11, in µs where the enumeration takes 0.5 ms at 8
  active rows); the projection is Euclidean in joint space, which needs no mass matrix on
  kinematic plants.

  The exactly symmetric case (the goal straight behind the obstacle) makes the projection
  vanish, and a saddle of the objective on the boundary is not a minimum the QP can leave by
  first-order rates. Where ‖s_i‖ < κ‖u_i‖ (κ = ``slide_circulation``), the sliding column is
  blended with the cone projection of a fixed joint-space circulation direction c
  (``circulation_direction``, default: the first joint, which swings a serial arm around the
  obstacle), scaled to ‖u_i‖, with blend γ = 1 − ‖s_i‖ / (κ‖u_i‖); its cost in the QP gets the
  incentive −γ κ |c_i| (c_i the task's own cost), so the QP takes it unless it hurts the
  objectives more.

  A projected task column need not decrease the objectives (when the task's descent lies
  along an active normal its projection can point uphill), so with ``slide_descent`` one more
  column, ``objectives~slide``, projects the steepest descent of the goal objectives instead
  (:class:`DescentTerm`): ∇fᵀP_K(−∇f) = −‖P_K(−∇f)‖² < 0 at every boundary point that is not
  stationary for f.

Both are off in the paper-faithful scenarios and on in the improved ones. When neither lets the
objectives decrease (a constrained local minimum, or a limit cycle along a boundary), the
stall recovery of :mod:`softprio.recovery` (``recover``) moves the robot to a posture that
meets the goals.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np

EscapeMetric = Literal["inertia", "identity"]

#: Tikhonov term ε of the tangent projection's Gram matrix (units of ∂g/∂q squared): keeps
#: nearly dependent active gradients (two links touching the same obstacle) well posed.
PROJECTION_DAMPING = 1e-9
#: Relative tolerance of the cone projection's feasibility test G_j d ≤ tol·(1 + ‖G‖‖x‖):
#: near a tie two subsets pass, whose projections differ by about this; the descent column
#: multiplies d by up to k_p e_f / λ², so 1e-10 let the compiled and reference ticks differ by
#: 3e-7, and 1e-13 (still far above rounding) keeps them within 1e-9.
PROJECTION_TOLERANCE = 1e-13

#: Relative weight μ of the α objective in the escape problem, min ½δᵀWδ + μ(½αᵀHα + fᵀα):
#: small enough that δ is least-norm to a relative O(μ), large enough to pick α sensibly.
ESCAPE_OBJECTIVE_WEIGHT = 1e-3
#: Ridge on α in the escape problem: keeps its Hessian positive definite and α well determined,
#: so that 1e-16 differences in the rows do not move the solution (compiled and reference escape
#: commands: 7e-9 apart with 1e-8, 1.1e-9 with 1e-5 once the collision rows came, 2e-11 with
#: 1e-3). Its price: the mean ‖δ‖ of the circling-ball test scene is 4 % larger than with 1e-5
#: (0.51 vs 0.49), the same worst ‖δ‖ and margins.
ESCAPE_RIDGE = 1e-3


@dataclass(frozen=True)
class SafetySettings:
    """Escape authority and sliding columns (see the module docstring).

    Attributes:
        escape: command U α + δ on ticks where the α-QP is infeasible.
        escape_metric: ``inertia`` (δᵀMδ) or ``identity`` (‖δ‖²).
        slide: add a sliding (tangent) column per selected objective task.
        slide_activation: enforced margin below which a constraint is active for the sliding
            columns [constraint units; m for clearances].
        slide_tasks: names of the tasks that get a sliding column; None = every frame
            position, axis alignment, orientation and gaze task.
        slide_descent: with ``slide``, one more sliding column (``objectives~slide``): the
            steepest descent −∇f of the weighted objectives projected onto the tangent cone.
        slide_circulation: κ, the ratio ‖N u‖ / ‖u‖ below which the circulation rule blends in.
        circulation_direction: the joint-space direction c (nv,), None = the first joint.
        recover: stall recovery (:mod:`softprio.recovery`): after ``recover_after`` [s] of
            stall, search a posture that meets the goals with every constraint kept and drive
            to it in joint space, the constraints still enforced; then the objectives resume.
        recover_after: stalled time [s] (beyond the stall window) before a search.
        recover_searches: most searches per controller (per episode).
    """

    escape: bool = False
    escape_metric: EscapeMetric = "inertia"
    slide: bool = False
    slide_activation: float = 0.02
    slide_tasks: tuple[str, ...] | None = None
    slide_descent: bool = True
    slide_circulation: float = 0.2
    circulation_direction: tuple[float, ...] | None = None
    recover: bool = False
    recover_after: float = 0.5
    recover_searches: int = 3

    def __post_init__(self) -> None:
        if not (np.isfinite(self.recover_after) and self.recover_after >= 0):
            raise ValueError(f"recover_after must be finite and ≥ 0 s, got {self.recover_after}")
        if self.recover_searches < 1:
            raise ValueError(f"recover_searches must be ≥ 1, got {self.recover_searches}")
        if self.escape_metric not in ("inertia", "identity"):
            raise ValueError(f"escape_metric must be 'inertia' or 'identity', got {self.escape_metric!r}")
        if not (np.isfinite(self.slide_activation) and self.slide_activation > 0):
            raise ValueError(f"slide_activation must be finite and > 0, got {self.slide_activation}")
        if not (np.isfinite(self.slide_circulation) and 0 <= self.slide_circulation < 1):
            raise ValueError(f"slide_circulation must be in [0, 1), got {self.slide_circulation}")
        if self.circulation_direction is not None:
            c = np.asarray(self.circulation_direction, dtype=float)
            if not (np.isfinite(c).all() and np.linalg.norm(c) > 0):
                raise ValueError("circulation_direction must be finite and non-zero")


#: Entry of the sliding indices that stands for the objectives' descent column (not a task).
DESCENT = -1


def sliding_task_indices(tasks: Sequence[object], names: Sequence[str] | None, descent: bool = False) -> list[int]:
    """Indices of the tasks that get a sliding column: those named, else those whose class says
    it serves an objective (``Task.slides``); raises on an unknown name. Then
    :data:`DESCENT` when ``descent`` (and at least one task slides: its columns set the scale)."""
    all_names = [t.name for t in tasks]  # type: ignore[attr-defined]
    if names is None:
        out = [i for i, t in enumerate(tasks) if getattr(t, "slides", False)]
    else:
        unknown = [n for n in names if n not in all_names]
        if unknown:
            raise ValueError(f"safety.slide_tasks names unknown tasks {unknown}; tasks are {all_names}")
        out = [all_names.index(n) for n in names]
    return [*out, DESCENT] if descent and out else out


@dataclass(frozen=True)
class DescentTerm:
    """The weighted goal objectives (those with a lowest value g_j*: target distances,
    alignments, gaze) as one scalar task for the descent column (see :func:`sliding_columns`).

    Attributes:
        gradient: ∇f = Σ w_j ∂g_j/∂q (nv,).
        error: e_f = Σ w_j (g_j − g_j*) ≥ 0.
        rate: ∇fᵀq̇ + ∂f/∂t, the objectives' current rate.
        kp, kd, damping: gains and damping λ of the first sliding task.
    """

    gradient: np.ndarray
    error: float
    rate: float
    kp: float
    kd: float
    damping: float

    def column(self, direction: np.ndarray) -> np.ndarray:
        """The acceleration along ``direction`` d that makes ∇fᵀq̈ = −(k_p e_f + k_d ḟ) when
        ∇fᵀd = −‖d‖², as for d = P_K(−∇f) (damped: ÷ (‖d‖² + λ²))."""
        dd = float(direction @ direction)
        return direction * (self.kp * self.error + self.kd * self.rate) / (dd + self.damping**2)


def circulation_vector(settings: SafetySettings, nv: int) -> np.ndarray:
    """The unit circulation direction c (nv,)."""
    if settings.circulation_direction is None:
        c = np.zeros(nv)
        c[0] = 1.0
        return c
    c = np.asarray(settings.circulation_direction, dtype=float)
    if c.size != nv:
        raise ValueError(f"safety.circulation_direction has {c.size} entries, the robot has {nv} joints")
    return c / np.linalg.norm(c)


#: Largest number of active constraints in the cone projection; beyond it the closest ones are
#: used (the reference enumerates 2^k subsets, each a k×k solve).
MAX_ACTIVE = 8


def cone_projection(Gc: np.ndarray, x: np.ndarray) -> np.ndarray:
    """The point of the cone {d : G_c d ≤ 0} closest to x: x − G_cᵀλ*, λ* ≥ 0 the non-negative
    least-squares multipliers, found as the subset S whose equality solve
    (G_S G_Sᵀ + εI) λ_S = G_S x has λ_S ≥ 0 and leaves G_j d ≤ 0 for every j (the KKT point)."""
    k = Gc.shape[0]
    scale = PROJECTION_TOLERANCE * (1.0 + float(np.linalg.norm(Gc)) * float(np.linalg.norm(x)))
    for mask in range(1 << k):  # subsets in a fixed order; the first KKT point is the projection
        S = [j for j in range(k) if mask >> j & 1]
        rest = [j for j in range(k) if not mask >> j & 1]
        d = x.copy()
        if S:
            GS = Gc[S]
            lam = np.linalg.solve(GS @ GS.T + PROJECTION_DAMPING * np.eye(len(S)), GS @ x)
            if (lam < 0).any():
                continue
            d = x - GS.T @ lam
        if (Gc[rest] @ d <= scale).all():  # rows in S hold with equality by construction
            return d
    return np.zeros_like(x)  # unreachable for a consistent cone (x = 0 is always feasible)


def sliding_columns(
    columns: np.ndarray,
    task_costs: np.ndarray,
    gradients: np.ndarray,
    enforced_margins: np.ndarray,
    inequality: np.ndarray,
    activation: float,
    kappa: float,
    circulation: np.ndarray,
    descent: DescentTerm | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Sliding columns S (nv, ns [+ 1]) and their cost incentives (ns [+ 1],) ≤ 0.

    With ``descent``, a last column slides the goal objectives themselves: the steepest descent
    −∇f projected onto the cone, d = P_K(−∇f), scaled by :meth:`DescentTerm.column` so that
    the objectives' predicted rate is a PD law. By Moreau's decomposition ∇fᵀd = −‖d‖² < 0
    wherever the boundary point is not stationary for f on the cone, so the column decreases
    the objectives there even when every projected task column increases them (the
    projection of a task column whose descent lies along an active normal can point uphill).
    It gets no circulation: at a stationary point it vanishes.

    Args:
        columns: the selected task columns u_i (nv, ns).
        task_costs: their own QP costs c_i (ns,).
        gradients: ∂g/∂q of every constraint (n_c, nv).
        enforced_margins: b_c − g of every constraint (n_c,) [constraint units].
        inequality: (n_c,) True for inequality constraints.
        activation: the activation margin.
        kappa: the circulation ratio κ.
        circulation: the unit circulation direction c (nv,).
        descent: the goal objectives as a scalar task, or None (no descent column).
    """
    nv, ns = columns.shape
    n_out = ns + (descent is not None)
    out, bonus = np.zeros((nv, n_out)), np.zeros(n_out)
    active = np.flatnonzero(inequality & (enforced_margins < activation))
    if ns == 0 or active.size == 0:
        return out, bonus
    active = active[np.argsort(enforced_margins[active], kind="stable")][:MAX_ACTIVE]
    phi = float(np.clip(1.0 - enforced_margins[active[0]] / activation, 0.0, 1.0))
    if phi == 0.0:
        return out, bonus
    Gc = gradients[np.sort(active)]
    circ = cone_projection(Gc, circulation)
    circ_norm = float(np.linalg.norm(circ))
    for i in range(ns):
        u = columns[:, i]
        s = cone_projection(Gc, u)
        u_norm, s_norm = float(np.linalg.norm(u)), float(np.linalg.norm(s))
        if kappa > 0 and u_norm > 0 and circ_norm > 0 and s_norm < kappa * u_norm:
            gamma = 1.0 - s_norm / (kappa * u_norm)
            s = s + gamma * (u_norm / circ_norm) * circ
            bonus[i] = -gamma * kappa * abs(task_costs[i])
        out[:, i] = phi * s
    if descent is not None:
        out[:, ns] = phi * descent.column(cone_projection(Gc, -descent.gradient))
    return out, phi * bonus
