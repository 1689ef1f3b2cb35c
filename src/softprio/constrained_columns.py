"""Constrained hierarchy columns: the task columns re-expressed as the increments of a strict task
hierarchy that keeps the weight QP's rows at every level (``tuner.columns: constrained``).

Hierarchy columns (:mod:`softprio.hierarchy_columns`) give each task what it adds to the tasks
above it, in their null space; mixed by weights, they leave the rows (clearances, limits) to the
weight QP. Where a row binds, the QP can only *scale* a column that pushes into it: the position
column shrinks, the damping column brakes, and the arm waits at the obstacle while the strict
hierarchy (the ``hqp`` peer) redirects its first task around it. On the UR5 campaigns that was
most of the gap in the time to converge (static placements: 2.08 s against hqp's 1.63 s over the
same ten scenes; see docs/guide/peers.md).

Here each level is solved *with* the rows, as the hqp peer's cascade does:

    x_0 = 0,  N_0 = I
    z_k = argmin ½‖J_k N z − (J_k u_k − J_k x_{k−1})‖² + ½λ²‖z‖²
          s.t.  lower − G x_{k−1} ≤ G N z ≤ upper − G x_{k−1}
    Δ_k = N_{k−1} z_k,   x_k = x_{k−1} + Δ_k,   N_k = N_{k−1} · null(J_k N_{k−1})

(G, lower, upper: every row of the weight QP in joint space, :meth:`SoftPriorityController.joint_rows`;
λ = :data:`~softprio.hierarchy_columns.HIERARCHY_DAMPING`, so that where no row binds Δ_k is the
hierarchy column exactly). With every weight at 1 the command Σ Δ_k is the strict hierarchy's
and keeps every row; the weights then trade the levels against the global objectives, and the
priority rule (``q_rule: priority``) holds them at 1 unless the objectives or rows ask
otherwise. z = 0 is feasible at every level after the first (x_{k−1} keeps the rows), so only
the first level can fail: when the rows cannot all hold, the cascade gives up the speed-dependent
tightening (``loosening``) first and then, as the weight QP does, the least penalised violation
(one slack per row), and the levels run in the rows so widened; the weight QP's own escape and
relaxation then decide the tick as before.

Each level is posed over z ∈ Rⁿᵛ with N padded by zero columns to nv: the padded entries of z
meet only λ²I and vanish exactly, and the problem keeps one shape for every level (the same
DAQP problem on the compiled tick).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Literal

import numpy as np

from softprio.hierarchy_columns import HIERARCHY_DAMPING
from softprio.linalg import null_space
from softprio.tuners.relaxation import BIG, relaxed_problem
from softprio.tuners.solvers import Backend, solve_daqp

#: How the first level met the rows: as posed, without the speed-dependent tightening, or with slack.
CascadeStatus = Literal["posed", "loosened", "relaxed"]
#: Penalty of the widened rows' slack, per unit of the row, as the weight QP's slack_weight.
CASCADE_SLACK_WEIGHT = 1e4
#: How far inside its bounds each level keeps a row [row units]: DAQP meets a bound to its primal
#: tolerance (1e-6), and the weight QP must find Σ Δ_k feasible when the cascade's rows are its own
#: (on Talos, rows met to −1e-6 by the cascade made the weight QP infeasible on 12 ticks of an
#: episode and sent them to the escape).
ROW_MARGIN = 1e-5
#: Ridge of the widening problem over x: picks the least-norm x among its optima.
WIDENING_RIDGE = 1e-9


def level_problem(
    J: np.ndarray, N: np.ndarray, u: np.ndarray, x: np.ndarray, G: np.ndarray, damping: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """H, f and the rows' matrix G Ñ of one level over z ∈ Rⁿᵛ (Ñ = N padded with zero columns)."""
    nv = u.size
    padded = np.zeros((nv, nv))
    padded[:, : N.shape[1]] = N
    A = J @ padded
    b = J @ u - J @ x
    H = A.T @ A + damping * damping * np.eye(nv)
    return H, -(A.T @ b), G @ padded


def level_bounds(
    G: np.ndarray, x: np.ndarray, lower: np.ndarray, upper: np.ndarray, first: bool, margin: float = ROW_MARGIN
) -> tuple[np.ndarray, np.ndarray]:
    """A level's bounds on G Ñ z: lower − G x and upper − G x narrowed by ``margin`` where the
    row leaves room for it, and after the first level never excluding z = 0, which x
    meets up to the solver's tolerance (a row it misses by 1e-10 would make the level infeasible
    to a strict solver)."""
    room = np.minimum(margin, 0.5 * np.maximum(upper - lower, 0.0))
    lo, up = lower + room - G @ x, upper - room - G @ x
    if first:
        return lo, up
    return np.minimum(lo, 0.0), np.maximum(up, 0.0)


def level_solution(
    H: np.ndarray, f: np.ndarray, GN: np.ndarray, lo: np.ndarray, up: np.ndarray, r: int, solve: Backend
) -> np.ndarray | None:
    """A level's z: the unconstrained optimum −H⁻¹f (its first r entries; the padding is 0) when
    it keeps the rows, which makes it the QP's optimum (H is positive definite), else the QP's
    solution by ``solve`` (None when it fails). Most levels of most ticks keep every row, and
    a solve of the r × r block costs less than the QP."""
    nv = f.size
    z = np.zeros(nv)
    z[:r] = np.linalg.solve(H[:r, :r], -f[:r])
    g = GN[:, :r] @ z[:r]
    if (g <= up).all() and (g >= lo).all():
        return z
    z, _, _ = solve(H, f, GN, lo, up, np.full(nv, -BIG), np.full(nv, BIG))
    return z


def constrained_hierarchy_columns(
    U: np.ndarray,
    jacobians: Sequence[np.ndarray | None],
    G: np.ndarray,
    lower: np.ndarray,
    upper: np.ndarray,
    loosening: np.ndarray | None = None,
    damping: float = HIERARCHY_DAMPING,
    solve: Backend = solve_daqp,
    slack_weights: np.ndarray | None = None,
) -> CascadeStatus:
    """Replace the first ``len(jacobians)`` columns of U (nv, n) in place by the constrained
    hierarchy increments Δ_k (see the module docstring) of its own columns u_k; a task whose
    Jacobian is None keeps its own column and takes no part. Rows: lower ≤ G x ≤ upper (m, nv),
    ``loosening`` (m,) ≥ 0 the room the rows give up before slack, ``slack_weights`` (m,) their
    slack's relative penalty. Returns how the first level met the rows."""
    nv = U.shape[0]
    x, N = np.zeros(nv), np.eye(nv)
    status: CascadeStatus = "posed"
    first = True
    own = U[:, : len(jacobians)].copy()
    for k, J in enumerate(jacobians):
        if J is None:
            continue
        J = np.atleast_2d(J)
        if N.shape[1] == 0 or J.shape[0] == 0:
            U[:, k] = 0.0
            continue
        H, f, GN = level_problem(J, N, own[:, k], x, G, damping)
        r = N.shape[1]
        z = level_solution(H, f, GN, *level_bounds(G, x, lower, upper, first), r, solve)
        if z is None and first:  # the first level: rows that hold only together, without room
            z = level_solution(H, f, GN, *level_bounds(G, x, lower, upper, first, 0.0), r, solve)
        if z is None and first:  # the rows cannot all hold
            if loosening is not None and loosening.any():
                status, upper = "loosened", upper + loosening
                z = level_solution(H, f, GN, *level_bounds(G, x, lower, upper, first), r, solve)
            if z is None:
                status = "relaxed"
                lower, upper = _widened(G, lower, upper, slack_weights, solve)
                z = level_solution(H, f, GN, *level_bounds(G, x, lower, upper, first), r, solve)
        if z is None:  # numerically only (z = 0 keeps the rows): this level adds nothing
            z = np.zeros(nv)
        first = False
        U[:, k] = N @ z[: N.shape[1]]
        x = x + U[:, k]
        N = null_space(J, N)
    return status


def _widened(
    G: np.ndarray, lower: np.ndarray, upper: np.ndarray, slack_weights: np.ndarray | None, solve: Backend
) -> tuple[np.ndarray, np.ndarray]:
    """The rows widened by the least penalised slack that makes them hold together (the weight
    QP's relaxed problem over x with no objective but a ridge), plus twice :data:`ROW_MARGIN` on
    each widened row: a level keeps ROW_MARGIN inside every row, and a row widened only to the
    least violation would leave the first level infeasible again (on Talos the first level then
    added nothing on such ticks, and the arm took 2.2 s to converge instead of 1.5 s)."""
    nv, m = G.shape[1], G.shape[0]
    rho = CASCADE_SLACK_WEIGHT * (np.ones(m) if slack_weights is None else slack_weights)
    free = np.full(nv, BIG)
    problem = relaxed_problem(WIDENING_RIDGE * np.eye(nv), np.zeros(nv), np.ascontiguousarray(G), lower, upper, rho,
                              -free, free)  # fmt: skip
    z, _, _ = solve(*problem)
    if z is None:
        return lower, upper
    slack = np.maximum(z[nv:], 0.0)
    # A widened row leaves the least violating x ROW_MARGIN inside it, as the levels keep rows.
    grow = np.where(slack > 0.0, slack + 2.0 * ROW_MARGIN, 0.0)
    return lower - grow, upper + grow

