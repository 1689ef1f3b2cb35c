"""The sliding columns of the compiled tick (:func:`softprio.safety.sliding_columns`): each
sliding task's column projected on the cone of the active constraints, plus circulation."""

from __future__ import annotations

import numpy as np
from numba import njit

from softprio.fast.dense import cholesky_solve
from softprio.safety import DESCENT, MAX_ACTIVE, PROJECTION_DAMPING, PROJECTION_TOLERANCE


@njit(cache=True)
def solve_passive(Q, b, passive, z):
    """z = the solution of Q_PP z_P = b_P on the passive set P (z = 0 elsewhere), by Cholesky:
    Q = G Gᵀ + εI is positive definite, so every principal submatrix is."""
    k = Q.shape[0]
    idx = np.empty(k, dtype=np.int64)
    m = 0
    for j in range(k):
        z[j] = 0.0
        if passive[j]:
            idx[m] = j
            m += 1
    G = np.empty((m, m))
    rhs = np.empty(m)
    for a in range(m):
        rhs[a] = b[idx[a]]
        for c in range(a + 1):
            G[a, c] = Q[idx[a], idx[c]]
    y = np.empty(m)
    cholesky_solve(G, rhs, m, y)
    for a in range(m):
        z[idx[a]] = y[a]


@njit(cache=True)
def cone_projection(Gc, x, out):
    """out = the point of {d : G_c d ≤ 0} closest to x, as :func:`softprio.safety.cone_projection`
    defines it: d = x − G_cᵀλ* with λ* the unique minimiser of ½‖x − G_cᵀλ‖² + ½ε‖λ‖² over λ ≥ 0
    (ε = PROJECTION_DAMPING). The reference enumerates the 2^k active subsets for the KKT point
    (≈ 0.5 ms at k = 8 here); this finds the same point by Lawson and Hanson's active set
    (a few Cholesky solves of at most k × k), stopping at the same tolerance."""
    k, nv = Gc.shape
    scale = PROJECTION_TOLERANCE * (1.0 + np.sqrt(np.sum(Gc * Gc)) * np.sqrt(np.sum(x * x)))
    Q = np.empty((k, k))
    b = np.empty(k)
    for a in range(k):
        acc = 0.0
        for c in range(nv):
            acc += Gc[a, c] * x[c]
        b[a] = acc
        for e in range(a + 1):
            acc = 0.0
            for c in range(nv):
                acc += Gc[a, c] * Gc[e, c]
            Q[a, e] = acc
            Q[e, a] = acc
        Q[a, a] += PROJECTION_DAMPING
    lam = np.zeros(k)
    z = np.zeros(k)
    w = np.empty(k)
    passive = np.zeros(k, dtype=np.bool_)
    for _ in range(30 * k + 30):  # each outer step adds a row; the bound guards against cycling
        # w = b − Qλ: for rows at λ_j = 0, G_j d; the KKT point has w_j ≤ tolerance there.
        best, j_best = scale, -1
        for a in range(k):
            acc = b[a]
            for e in range(k):
                acc -= Q[a, e] * lam[e]
            w[a] = acc
            if not passive[a] and acc > best:
                best, j_best = acc, a
        if j_best < 0:
            break
        passive[j_best] = True
        for _inner in range(k + 1):
            solve_passive(Q, b, passive, z)
            step, leaving = 1.0, -1
            for a in range(k):
                if passive[a] and z[a] <= 0.0:
                    ratio = lam[a] / (lam[a] - z[a]) if lam[a] - z[a] > 0.0 else 0.0
                    if leaving < 0 or ratio < step:
                        step, leaving = ratio, a
            if leaving < 0:
                for a in range(k):
                    lam[a] = z[a]
                break
            for a in range(k):
                lam[a] += step * (z[a] - lam[a])
            # The row that limited the step leaves (exactly: rounding must not keep it at +1e-17).
            passive[leaving] = False
            lam[leaving] = 0.0
            for a in range(k):
                if passive[a] and lam[a] <= 0.0:
                    passive[a] = False
                    lam[a] = 0.0
    for c in range(nv):
        acc = x[c]
        for a in range(k):
            acc -= Gc[a, c] * lam[a]
        out[c] = acc


@njit(cache=True)
def sliding_columns(U, n_tasks, slide_idx, total, dt, cgrad, con_out_value, con_f, activation, kappa, circ, bonus,
             goal, goal_error, goal_rate, gains):  # fmt: skip
    """The sliding columns U[:, n_tasks:] and their cost incentives, as
    :func:`softprio.safety.sliding_columns` (the descent column from the goal objectives'
    gradient, error and rate and the gains (k_p, k_d, λ) of the first sliding task)."""
    nv, ns, nc = U.shape[0], slide_idx.size, cgrad.shape[0]
    for s in range(ns):
        bonus[s] = 0.0
        for c in range(nv):
            U[c, n_tasks + s] = 0.0
    act = np.zeros(nc, dtype=np.int64)
    margins = np.zeros(nc)
    k = 0
    for j in range(nc):
        if con_f[j, 2] != 0.0:
            continue
        margin = (con_f[j, 1] - con_f[j, 3]) - con_out_value[j]
        if margin < activation:
            act[k] = j
            margins[k] = margin
            k += 1
    if ns == 0 or k == 0:
        return
    # The MAX_ACTIVE smallest margins (ties: the first row), by a stable insertion sort:
    # NumPy's sorts cost seconds of compile time for a list this short.
    order = np.arange(k)
    for a in range(1, k):
        b = a
        while b > 0 and margins[order[b - 1]] > margins[order[b]]:
            order[b - 1], order[b] = order[b], order[b - 1]
            b -= 1
    phi = min(max(1.0 - margins[order[0]] / activation, 0.0), 1.0)
    if phi == 0.0:
        return
    chosen = act[order[: min(k, MAX_ACTIVE)]]
    for a in range(1, chosen.size):
        b = a
        while b > 0 and chosen[b - 1] > chosen[b]:
            chosen[b - 1], chosen[b] = chosen[b], chosen[b - 1]
            b -= 1
    Gc = np.empty((chosen.size, nv))
    for a in range(chosen.size):
        Gc[a] = cgrad[chosen[a]]
    circ_p = np.zeros(nv)
    cone_projection(Gc, np.ascontiguousarray(circ), circ_p)
    circ_norm = np.sqrt(np.sum(circ_p * circ_p))
    u = np.zeros(nv)
    t = np.zeros(nv)
    for s in range(ns):
        if slide_idx[s] == DESCENT:
            for c in range(nv):
                u[c] = -goal[c]
            cone_projection(Gc, u, t)
            scale = phi * (gains[0] * goal_error + gains[1] * goal_rate) / (np.sum(t * t) + gains[2] * gains[2])
            for c in range(nv):
                U[c, n_tasks + s] = scale * t[c]
            continue
        own = 0.0
        for c in range(nv):
            u[c] = U[c, slide_idx[s]]
            own += total[c] * u[c]
        own *= dt
        cone_projection(Gc, u, t)
        u_norm = np.sqrt(np.sum(u * u))
        t_norm = np.sqrt(np.sum(t * t))
        if kappa > 0.0 and u_norm > 0.0 and circ_norm > 0.0 and t_norm < kappa * u_norm:
            gamma = 1.0 - t_norm / (kappa * u_norm)
            for c in range(nv):
                t[c] += gamma * (u_norm / circ_norm) * circ_p[c]
            bonus[s] = -phi * gamma * kappa * abs(own)
        for c in range(nv):
            U[c, n_tasks + s] = phi * t[c]
