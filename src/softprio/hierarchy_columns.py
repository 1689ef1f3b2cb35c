"""Hierarchy columns: the task columns of the weight QP re-expressed as the increments of a strict
task hierarchy in the scenario's task order (``tuner.columns: hierarchy``).

The paper's columns are each task's own least-squares command u_k (eq. 5-7). Mixed by weights,
conflicting columns partly cancel: the posture column pulls the tool away from its goal as
much as the position column pulls it there, and the weights hedge between them. Here column k
is instead what task k adds to the tasks above it, in the null space they leave:

    x_0 = 0,  N_0 = I
    Δ_k = N_{k−1} (J_k N_{k−1})^#λ (J_k u_k − J_k x_{k−1}),   x_k = x_{k−1} + Δ_k
    N_k = N_{k−1} · null(J_k N_{k−1})

with (·)^#λ the damped pseudo-inverse (:data:`HIERARCHY_DAMPING`). With every weight at 1 the
command Σ Δ_k is the strict hierarchy's (the ``hqp`` peer's cascade without its hard rows), and
a lower task's column no longer disturbs a higher task: J_i Δ_k = 0 for i < k wherever J_i N
keeps its rank. The weights then scale each level's contribution, the weight QP's rows
(clearances, limits) decide how much of each level the tick can afford, and a level given
up no longer takes the others with it. The priority rule of :class:`~softprio.tuners.QPTuner`
(``q_rule: priority``) pulls each weight towards 1 with a strength falling with its rank.

The same columns at the three control levels: accelerations (acceleration and torque level,
J q̈ targets) or velocities (velocity level), since each u_k is at the level of its task's rows.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numba import njit

from softprio.linalg import RANK_TOLERANCE, null_space

#: λ of the damped pseudo-inverse of each projected task J_k N [unitless]: bounds ‖Δ_k‖ by
#: ‖J_k u_k − J_k x‖ / (2λ) where the projected task is nearly singular (a task that the levels
#: above have almost used up).
HIERARCHY_DAMPING = 1e-2


def hierarchy_columns(
    U: np.ndarray, jacobians: Sequence[np.ndarray | None], damping: float = HIERARCHY_DAMPING
) -> None:
    """Replace the first ``len(jacobians)`` columns of U (nv, n) in place by the hierarchy
    increments Δ_k of its own columns u_k, task k of Jacobian ``jacobians[k]`` (m_k, nv) in
    priority order; a task whose Jacobian is None keeps its own column and takes no part in the
    hierarchy (:attr:`softprio.tasks.base.Task.in_hierarchy`); later columns of U (the sliding
    ones) are left as they are."""
    nv = U.shape[0]
    x, N = np.zeros(nv), np.eye(nv)
    for k, J in enumerate(jacobians):
        if J is None:
            continue
        J = np.atleast_2d(J)
        if N.shape[1] == 0 or J.shape[0] == 0:
            U[:, k] = 0.0
            continue
        A = J @ N
        gram = A @ A.T
        gram.flat[:: gram.shape[0] + 1] += damping * damping
        z = A.T @ np.linalg.solve(gram, J @ U[:, k] - J @ x)
        U[:, k] = N @ z
        x = x + U[:, k]
        N = null_space(J, N)


@njit(cache=True)
def hierarchy_columns_compiled(U, jac, m_rows, damping):
    """:func:`hierarchy_columns` on the compiled tick: task k's Jacobian is ``jac[k, :m_rows[k]]``
    (jac: n_tasks × rows × nv); m_rows[k] < 0 keeps its column (no Jacobian). The same
    arithmetic as the NumPy form, LAPACK's SVD and LU included."""
    nv = U.shape[0]
    x = np.zeros(nv)
    N = np.eye(nv)
    for k in range(m_rows.size):
        m = m_rows[k]
        if m < 0:
            continue
        r = N.shape[1]
        if r == 0 or m == 0:
            for c in range(nv):
                U[c, k] = 0.0
            continue
        J = np.ascontiguousarray(jac[k, :m])
        A = J @ N
        gram = A @ A.T
        for a in range(m):
            gram[a, a] += damping * damping
        b = J @ np.ascontiguousarray(U[:, k]) - J @ x
        z = A.T @ np.linalg.solve(gram, b)
        d = N @ z
        for c in range(nv):
            U[c, k] = d[c]
            x[c] += d[c]
        _, s, vt = np.linalg.svd(A)
        tol = max(RANK_TOLERANCE * (s[0] if s.size else 0.0), 1e-9)
        rank = 0
        for i in range(s.size):
            if s[i] > tol:
                rank += 1
        N = N @ np.ascontiguousarray(vt[rank:].T)
