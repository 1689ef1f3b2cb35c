"""Small dense linear algebra used in the hot loop."""

from __future__ import annotations

import numpy as np


def skew(x: np.ndarray) -> np.ndarray:
    """The matrix [x]× with [x]× y = x × y."""
    return np.array([[0.0, -x[2], x[1]], [x[2], 0.0, -x[0]], [-x[1], x[0], 0.0]])


def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a × b for 3-vectors (``np.cross`` costs ≈ 10 µs per call on small inputs)."""
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])


#: Default singular-value threshold ε of the variable damping (see :func:`damped_least_squares`).
SINGULAR_THRESHOLD = 0.15


def damped_least_squares(
    jacobian: np.ndarray,
    rhs: np.ndarray,
    damping: float,
    damping_max: float = 0.0,
    threshold: float = SINGULAR_THRESHOLD,
) -> np.ndarray:
    """Minimiser of ‖J x − rhs‖² + λ²‖x‖²: x = Jᵀ (J Jᵀ + λ² I)⁻¹ rhs.

    Solving the m×m normal equations (m = task dimension ≤ 6) is several times faster than
    ``np.linalg.pinv`` and exact for λ → 0 on full-row-rank Jacobians; λ bounds the gain
    ‖x‖/‖rhs‖ by 1/(2λ) at singularities.

    Variable damping (``damping_max`` > 0, Nakamura-Hanafusa / Chiaverini): near a singularity,
    where the smallest singular value σ of J falls below ``threshold`` ε,
    λ² = damping² + damping_max²·(1 − (σ/ε)²), so the inverse stops amplifying the nearly
    singular direction (whose large joint motions would otherwise disturb every other task and
    can make the QP drop the task altogether); away from singularities λ = damping.
    """
    m = jacobian.shape[0]
    gram = jacobian @ jacobian.T
    lam2 = damping * damping
    if damping_max > 0.0:
        sigma2 = max(float(np.linalg.eigvalsh(gram)[0]), 0.0)
        if sigma2 < threshold * threshold:
            lam2 += damping_max * damping_max * (1.0 - sigma2 / (threshold * threshold))
    gram.flat[:: m + 1] += lam2
    return jacobian.T @ np.linalg.solve(gram, rhs)


#: Singular values of A N below this fraction of the largest (or 1e-9 absolute) count as zero
#: in :func:`null_space`.
RANK_TOLERANCE = 1e-9


def null_space(A: np.ndarray, N: np.ndarray) -> np.ndarray:
    """N · (an orthonormal basis of the null space of A N): the directions of N that A does not
    see (N itself when A has no rows or N no columns)."""
    if N.shape[1] == 0 or A.shape[0] == 0:
        return N
    _, s, vt = np.linalg.svd(A @ N)
    tol = max(RANK_TOLERANCE * (s[0] if s.size else 0.0), 1e-9)
    rank = int(np.sum(s > tol))
    return N @ vt[rank:].T
