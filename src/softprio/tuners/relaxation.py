"""The QPs of an infeasible tick, built in one compiled call each (both tick paths use them):
the escape problem over (α, δ) and the relaxed problem with one slack per row
(:meth:`softprio.tuners.QPTuner.solve_infeasible` defines them). Why compiled: built from NumPy
operations they cost a few hundred µs per infeasible tick on a 2-core machine, more than the
solves of the escape problem themselves; the arithmetic is the same, entry by entry."""

from __future__ import annotations

import numpy as np
from numba import njit

#: Bounds beyond this magnitude are infinite for the solvers.
BIG = 1e30


@njit(cache=True)
def escape_problem(H, f, A, G, W, weight, ridge, lb, ub):
    """min ½ zᵀ Hz z + fzᵀ z over z = (α, δ), rows [A G], bounds (lb, ub) on α and none on δ:
    Hz = [[weight·H + ridge·I, 0], [0, W]], fz = (weight·f, 0)."""
    n, nd, m = f.size, W.shape[0], A.shape[0]
    Hz = np.zeros((n + nd, n + nd))
    for i in range(n):
        for j in range(n):
            Hz[i, j] = weight * H[i, j] + ridge * (1.0 if i == j else 0.0)
    for i in range(nd):
        for j in range(nd):
            Hz[n + i, n + j] = W[i, j]
    fz = np.zeros(n + nd)
    for i in range(n):
        fz[i] = weight * f[i]
    Az = np.empty((m, n + nd))
    for r in range(m):
        for j in range(n):
            Az[r, j] = A[r, j]
        for j in range(nd):
            Az[r, n + j] = G[r, j]
    lbz, ubz = np.empty(n + nd), np.empty(n + nd)
    for i in range(n):
        lbz[i], ubz[i] = lb[i], ub[i]
    for i in range(n, n + nd):
        lbz[i], ubz[i] = -BIG, BIG
    return Hz, fz, Az, lbz, ubz


@njit(cache=True)
def relaxed_problem(H, f, A, lower, upper, rho, lb, ub):
    """One slack s ≥ 0 per row: min ½xᵀHx + fᵀx + Σ ρ_j (s_j² + s_j) s.t. lower ≤ Ax + s and
    Ax − s ≤ upper; returns (H2, f2, A2, lower2, upper2, lb2, ub2) over (x, s), the simple bounds
    clipped to ±BIG."""
    n, m = f.size, A.shape[0]
    H2 = np.zeros((n + m, n + m))
    for i in range(n):
        for j in range(n):
            H2[i, j] = H[i, j]
    f2 = np.empty(n + m)
    for i in range(n):
        f2[i] = f[i]
    for j in range(m):
        H2[n + j, n + j] = 2.0 * rho[j]
        f2[n + j] = rho[j]
    A2 = np.empty((2 * m, n + m))
    for r in range(m):
        for c in range(n):
            A2[r, c] = A[r, c]
            A2[m + r, c] = A[r, c]
        for c in range(m):  # +I over −I (whose zeros are −0.0, as NumPy's −eye has them)
            A2[r, n + c] = 1.0 if r == c else 0.0
            A2[m + r, n + c] = -1.0 if r == c else -0.0
    lo2, up2 = np.empty(2 * m), np.empty(2 * m)
    for r in range(m):
        lo2[r], up2[r] = lower[r], np.inf
        lo2[m + r], up2[m + r] = -np.inf, upper[r]
    lb2, ub2 = np.empty(n + m), np.empty(n + m)
    for i in range(n):
        lb2[i], ub2[i] = max(lb[i], -BIG), min(ub[i], BIG)
    for j in range(m):
        lb2[n + j], ub2[n + j] = 0.0, BIG
    return H2, f2, A2, lo2, up2, lb2, ub2


@njit(cache=True)
def relaxed_problem_on_rows(H, f, A, lower, upper, rho, lb, ub, rows):
    """:func:`relaxed_problem` with slacks only on ``rows`` (sorted indices, k of them): over
    (x, s) with s (k,), rows[i]'s two copies lower ≤ Ax + s_i and Ax − s_i ≤ upper first (2k
    rows), then every other row once, hard: lower ≤ Ax ≤ upper (m − k rows, in their order)."""
    n, m, k = f.size, A.shape[0], rows.size
    relaxed = np.zeros(m, dtype=np.bool_)
    for i in range(k):
        relaxed[rows[i]] = True
    H2 = np.zeros((n + k, n + k))
    for i in range(n):
        for j in range(n):
            H2[i, j] = H[i, j]
    f2 = np.empty(n + k)
    for i in range(n):
        f2[i] = f[i]
    for i in range(k):
        H2[n + i, n + i] = 2.0 * rho[rows[i]]
        f2[n + i] = rho[rows[i]]
    A2 = np.zeros((m + k, n + k))
    lo2, up2 = np.empty(m + k), np.empty(m + k)
    for i in range(k):
        r = rows[i]
        for c in range(n):
            A2[2 * i, c] = A[r, c]
            A2[2 * i + 1, c] = A[r, c]
        A2[2 * i, n + i], A2[2 * i + 1, n + i] = 1.0, -1.0
        lo2[2 * i], up2[2 * i] = lower[r], np.inf
        lo2[2 * i + 1], up2[2 * i + 1] = -np.inf, upper[r]
    out = 2 * k
    for r in range(m):
        if relaxed[r]:
            continue
        for c in range(n):
            A2[out, c] = A[r, c]
        lo2[out], up2[out] = lower[r], upper[r]
        out += 1
    lb2, ub2 = np.empty(n + k), np.empty(n + k)
    for i in range(n):
        lb2[i], ub2[i] = max(lb[i], -BIG), min(ub[i], BIG)
    for i in range(k):
        lb2[n + i], ub2[n + i] = 0.0, BIG
    return H2, f2, A2, lo2, up2, lb2, ub2
