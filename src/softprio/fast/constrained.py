"""The constrained hierarchy columns of the compiled tick
(:func:`softprio.constrained_columns.constrained_hierarchy_columns`): the same cascade, each level
solved by DAQP's C entry point on buffers made once per controller, LAPACK's SVD for the null
spaces. Called between the kernel's two stages (:func:`softprio.fast.kernel.tick_packed`), not
from the kernel, so its compile (about 15 s on a first use, then cached) adds nothing to the
kernel's."""

from __future__ import annotations

import numpy as np
from numba import njit

from softprio.fast.daqp_native import quadprog
from softprio.linalg import RANK_TOLERANCE
from softprio.tuners.relaxation import BIG, relaxed_problem

#: Status codes of :func:`constrained_columns` (the reference's names, in this order).
STATUSES = ("posed", "loosened", "relaxed")


@njit(cache=True)
def _solve(qp, H, f, A, lo, up, lb, ub):
    """min ½zᵀHz + fᵀz, lo ≤ Az ≤ up, lb ≤ z ≤ ub on the native QP ``qp`` = (addresses, H, f, A,
    bupper, blower, sense, x, flag_iter) as :func:`softprio.tuners.solvers.solve_daqp` poses it;
    True when solved (the solution in qp[7])."""
    addresses, Hb, fb, Ab, bu, bl, sense, _, flag_iter = qp
    n, m = f.size, A.shape[0]
    for i in range(n):
        fb[i] = f[i]
        bu[i], bl[i] = min(ub[i], BIG), max(lb[i], -BIG)
        sense[i] = 0
        for c in range(n):
            Hb[i, c] = H[i, c]
    for j in range(m):
        for c in range(n):
            Ab[j, c] = A[j, c]
        bu[n + j] = min(up[j], BIG)
        bl[n + j] = max(lo[j], -BIG)
        sense[n + j] = 5 if lo[j] == up[j] else 0
    quadprog(addresses)
    return flag_iter[0] == 1 or flag_iter[0] == 2


@njit(cache=True)
def _widened(G, lower, upper, rho, ridge, margin, wide):
    """The rows widened by the least penalised slack, plus 2 margin (the reference's ``_widened``)."""
    nv, m = G.shape[1], G.shape[0]
    free = np.full(nv, BIG)
    problem = relaxed_problem(ridge * np.eye(nv), np.zeros(nv), G, lower, upper, rho, -free, free)
    lo_w, up_w = lower.copy(), upper.copy()
    if _solve(wide, *problem):
        x = wide[7]
        for j in range(m):
            s = max(x[nv + j], 0.0)
            grow = s + 2.0 * margin if s > 0.0 else 0.0
            lo_w[j] = lower[j] - grow
            up_w[j] = upper[j] + grow
    return lo_w, up_w


@njit(cache=True)
def _times_basis(M, N, r, out):
    """out[:M rows] = M Ñ: M (rows × nv) times N's r columns, zero in out's columns beyond r."""
    for i in range(M.shape[0]):
        for a in range(out.shape[1]):
            acc = 0.0
            if a < r:
                for c in range(M.shape[1]):
                    acc += M[i, c] * N[c, a]
            out[i, a] = acc


@njit(cache=True)
def _unconstrained(H, f, r, z):
    """z = −H⁻¹f on the leading r × r block (the padding: 0), by Cholesky: H = AᵀA + λ²I."""
    nv = z.size
    L = np.zeros((r, r))
    for i in range(r):
        for j in range(i + 1):
            acc = H[i, j]
            for k in range(j):
                acc -= L[i, k] * L[j, k]
            L[i, j] = np.sqrt(acc) if i == j else acc / L[j, j]
    y = np.zeros(r)
    for i in range(r):
        acc = -f[i]
        for k in range(i):
            acc -= L[i, k] * y[k]
        y[i] = acc / L[i, i]
    for i in range(nv):
        z[i] = 0.0
    for i in range(r - 1, -1, -1):
        acc = y[i]
        for k in range(i + 1, r):
            acc -= L[k, i] * z[k]
        z[i] = acc / L[i, i]


@njit(cache=True)
def constrained_columns(U, jac, m_rows, G, lower, upper, loosening, slack_w, damping, margin, slack_weight, ridge,
                        level, wide):  # fmt: skip
    """The cascade on U's first m_rows.size columns in place: task k's Jacobian is
    ``jac[k, :m_rows[k]]``, m_rows[k] < 0 keeps its own column; rows lower ≤ G x ≤ upper,
    ``loosening`` the room given up before slack, ``slack_w`` the slack weights; ``level`` and
    ``wide`` the native QPs of a level (nv, rows) and of the widening problem (nv + rows,
    2 rows). Returns the index of the status in :data:`STATUSES`. Small products are loops:
    BLAS calls cost more than the arithmetic at these sizes."""
    nv, n_rows = U.shape[0], G.shape[0]
    x = np.zeros(nv)
    N = np.eye(nv)
    status = 0
    first = True
    loose = False
    for j in range(loosening.size):
        loose = loose or loosening[j] != 0.0
    last = -1
    for k in range(m_rows.size):
        if m_rows[k] >= 0:
            last = k
    own = U[:, : m_rows.size].copy()
    A = np.zeros((max(6, nv), nv))
    H = np.zeros((nv, nv))
    f = np.zeros(nv)
    b = np.zeros(max(6, nv))
    GN = np.zeros((n_rows, nv))
    Gx = np.zeros(n_rows)
    z = np.zeros(nv)
    for k in range(m_rows.size):
        m = m_rows[k]
        if m < 0:
            continue
        r = N.shape[1]
        if r == 0 or m == 0:
            for c in range(nv):
                U[c, k] = 0.0
            continue
        J = jac[k, :m]
        _times_basis(J, N, r, A)  # A = J Ñ
        for i in range(m):  # b = J u − J x
            bi = 0.0
            for c in range(nv):
                bi += J[i, c] * own[c, k]
            for c in range(nv):
                bi -= J[i, c] * x[c]
            b[i] = bi
        for a in range(nv):  # H = AᵀA + λ²I, f = −Aᵀb
            acc = 0.0
            for i in range(m):
                acc += A[i, a] * b[i]
            f[a] = -acc
            for e in range(nv):
                acc = 0.0
                for i in range(m):
                    acc += A[i, a] * A[i, e]
                H[a, e] = acc + (damping * damping if a == e else 0.0)
        _times_basis(G, N, r, GN)
        for j in range(n_rows):
            acc = 0.0
            for c in range(nv):
                acc += G[j, c] * x[c]
            Gx[j] = acc
        ok = _level(H, f, GN, Gx, lower, upper, margin, first, r, z, level)
        if not ok and first:  # rows that hold only together, without room
            ok = _level(H, f, GN, Gx, lower, upper, 0.0, first, r, z, level)
        if not ok and first:
            if loose:
                status = 1
                upper = upper + loosening
                ok = _level(H, f, GN, Gx, lower, upper, margin, first, r, z, level)
            if not ok:
                status = 2
                lower, upper = _widened(G, lower, upper, slack_weight * slack_w, ridge, margin, wide)
                ok = _level(H, f, GN, Gx, lower, upper, margin, first, r, z, level)
        first = False
        for c in range(nv):
            acc = 0.0
            if ok:
                for a in range(r):
                    acc += N[c, a] * z[a]
            U[c, k] = acc
            x[c] += acc
        if k == last:  # no level below needs the null space
            break
        JN = np.zeros((m, r))
        _times_basis(J, N, r, JN)
        _, s, vt = np.linalg.svd(JN)
        tol = max(RANK_TOLERANCE * (s[0] if s.size else 0.0), 1e-9)
        rank = 0
        for i in range(s.size):
            if s[i] > tol:
                rank += 1
        N = N @ np.ascontiguousarray(vt[rank:].T)
    return status


@njit(cache=True)
def _level(H, f, GN, Gx, lower, upper, margin, first, r, z, level):
    """One level: the unconstrained optimum when it keeps the rows (then it is the QP's), else
    the QP by DAQP; z (nv) the solution, True when there is one."""
    n_rows = GN.shape[0]
    lo, up = np.empty(n_rows), np.empty(n_rows)
    for j in range(n_rows):
        room = min(margin, 0.5 * max(upper[j] - lower[j], 0.0))
        lo[j] = lower[j] + room - Gx[j]
        up[j] = upper[j] - room - Gx[j]
        if not first:  # never excluding z = 0 (level_bounds)
            lo[j] = min(lo[j], 0.0)
            up[j] = max(up[j], 0.0)
    _unconstrained(H, f, r, z)
    feasible = True
    for j in range(n_rows):
        acc = 0.0
        for a in range(r):
            acc += GN[j, a] * z[a]
        if acc > up[j] or acc < lo[j]:
            feasible = False
            break
    if feasible:
        return True
    free = np.full(z.size, BIG)
    ok = _solve(level, H, f, GN, lo, up, -free, free)
    if ok:
        x = level[7]
        for a in range(z.size):
            z[a] = x[a]
    return ok
