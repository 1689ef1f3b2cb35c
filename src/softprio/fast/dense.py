"""Small dense solves of the compiled tick: Cholesky on a leading block, and the damped
least-squares column of a task (as :func:`softprio.linalg.damped_least_squares`)."""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True)
def cholesky_solve(g, rhs, m, y):
    """y[:m] = G⁻¹ rhs[:m] for the symmetric positive definite leading m×m block G of g, given by
    its lower triangle: Cholesky G = L Lᵀ (L written over g's lower triangle), then two
    triangular solves."""
    for a in range(m):
        for b in range(a + 1):
            s = g[a, b]
            for c in range(b):
                s -= g[a, c] * g[b, c]
            if a == b:
                g[a, a] = np.sqrt(s)
            else:
                g[a, b] = s / g[b, b]
    for a in range(m):
        s = rhs[a]
        for c in range(a):
            s -= g[a, c] * y[c]
        y[a] = s / g[a, a]
    for a in range(m - 1, -1, -1):
        s = y[a]
        for c in range(a + 1, m):
            s -= g[c, a] * y[c]
        y[a] = s / g[a, a]


@njit(cache=True, fastmath=False)
def dls_column(jac, m, rhs, damping, damping_max, threshold, out):
    """out = −Jᵀ (J Jᵀ + λ² I)⁻¹ rhs for an m×nv J (m ≤ 6), by Cholesky; λ as
    :func:`softprio.linalg.damped_least_squares` (variable near singularities when damping_max > 0)."""
    nv = jac.shape[1]
    g = np.zeros((6, 6))
    for a in range(m):
        for b in range(a + 1):
            s = 0.0
            for c in range(nv):
                s += jac[a, c] * jac[b, c]
            g[a, b] = s
    lam2 = damping * damping
    if damping_max > 0.0:
        full = np.empty((m, m))
        for a in range(m):
            for b in range(a + 1):
                full[a, b] = g[a, b]
                full[b, a] = g[a, b]
        sigma2 = max(np.linalg.eigvalsh(full)[0], 0.0)
        if sigma2 < threshold * threshold:
            lam2 += damping_max * damping_max * (1.0 - sigma2 / (threshold * threshold))
    for a in range(m):
        g[a, a] += lam2
    y = np.zeros(6)
    cholesky_solve(g, rhs, m, y)
    for c in range(nv):
        s = 0.0
        for a in range(m):
            s += jac[a, c] * y[a]
        out[c] = -s
