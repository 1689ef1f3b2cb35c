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
def _solve(qp, H, f, A, lo, up):
    """min ½zᵀHz + fᵀz, lo ≤ Az ≤ up, z free, on the native QP ``qp`` = (addresses, H, f, A,
    bupper, blower, sense, x, flag_iter) as :func:`softprio.tuners.solvers.solve_daqp` poses it;
    True when solved (the solution in qp[7])."""
    addresses, Hb, fb, Ab, bu, bl, sense, _, flag_iter = qp
    n, m = f.size, A.shape[0]
    for i in range(n):
        fb[i] = f[i]
        bu[i], bl[i] = BIG, -BIG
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
def _widened(G, lower, upper, rho, ridge, wide):
    """The rows widened by the least penalised slack (the reference's ``_widened``)."""
    nv, m = G.shape[1], G.shape[0]
    free = np.full(nv, BIG)
    H2, f2, A2, lo2, up2, lb2, ub2 = relaxed_problem(ridge * np.eye(nv), np.zeros(nv), G, lower, upper, rho,
                                                     -free, free)  # fmt: skip
    addresses, Hb, fb, Ab, bu, bl, sense, x, flag_iter = wide
    n2, m2 = f2.size, A2.shape[0]
    for i in range(n2):
        fb[i] = f2[i]
        bu[i], bl[i] = min(ub2[i], BIG), max(lb2[i], -BIG)
        sense[i] = 0
        for c in range(n2):
            Hb[i, c] = H2[i, c]
    for j in range(m2):
        for c in range(n2):
            Ab[j, c] = A2[j, c]
        bu[n2 + j] = min(up2[j], BIG)
        bl[n2 + j] = max(lo2[j], -BIG)
        sense[n2 + j] = 5 if lo2[j] == up2[j] else 0
    quadprog(addresses)
    lo_w, up_w = lower.copy(), upper.copy()
    if flag_iter[0] == 1 or flag_iter[0] == 2:
        for j in range(m):
            s = max(x[nv + j], 0.0)
            lo_w[j] = lower[j] - s
            up_w[j] = upper[j] + s
    return lo_w, up_w


@njit(cache=True)
def constrained_columns(U, jac, m_rows, G, lower, upper, loosening, slack_w, damping, margin, slack_weight, ridge,
                        level, wide):  # fmt: skip
    """The cascade on U's first m_rows.size columns in place: task k's Jacobian is
    ``jac[k, :m_rows[k]]``, m_rows[k] < 0 keeps its own column; rows lower ≤ G x ≤ upper,
    ``loosening`` the room given up before slack, ``slack_w`` the slack weights; ``level`` and
    ``wide`` the native QPs of a level (nv, rows) and of the widening problem (nv + rows,
    2 rows). Returns the index of the status in :data:`STATUSES`."""
    nv = U.shape[0]
    x = np.zeros(nv)
    N = np.eye(nv)
    status = 0
    first = True
    loose = False
    for j in range(loosening.size):
        loose = loose or loosening[j] != 0.0
    own = U[:, : m_rows.size].copy()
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
        padded = np.zeros((nv, nv))
        padded[:, :r] = N
        A = J @ padded
        b = J @ np.ascontiguousarray(own[:, k]) - J @ x
        H = A.T @ A
        for i in range(nv):
            H[i, i] += damping * damping
        f = -(A.T @ b)
        GN = G @ padded
        Gx = G @ x
        room = np.minimum(margin, 0.5 * np.maximum(upper - lower, 0.0))
        lo = lower + room - Gx
        up = upper - room - Gx
        if not first:  # never excluding z = 0 (level_bounds)
            lo = np.minimum(lo, 0.0)
            up = np.maximum(up, 0.0)
        ok = _solve(level, H, f, GN, lo, up)
        if not ok and first:
            if loose:
                status = 1
                upper = upper + loosening
                room = np.minimum(margin, 0.5 * np.maximum(upper - lower, 0.0))
                ok = _solve(level, H, f, GN, lower + room - Gx, upper - room - Gx)
            if not ok:
                status = 2
                lower, upper = _widened(G, lower, upper, slack_weight * slack_w, ridge, wide)
                room = np.minimum(margin, 0.5 * np.maximum(upper - lower, 0.0))
                ok = _solve(level, H, f, GN, lower + room - Gx, upper - room - Gx)
        first = False
        z = level[7]
        for c in range(nv):
            acc = 0.0
            if ok:
                for a in range(r):
                    acc += N[c, a] * z[a]
            U[c, k] = acc
            x[c] += acc
        _, s, vt = np.linalg.svd(J @ N)
        tol = max(RANK_TOLERANCE * (s[0] if s.size else 0.0), 1e-9)
        rank = 0
        for i in range(s.size):
            if s[i] > tol:
                rank += 1
        N = N @ np.ascontiguousarray(vt[rank:].T)
    return status
