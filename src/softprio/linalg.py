"""Small dense linear algebra used in the hot loop."""

from __future__ import annotations

import numpy as np


def skew(x: np.ndarray) -> np.ndarray:
    """The matrix [x]× with [x]× y = x × y."""
    return np.array([[0.0, -x[2], x[1]], [x[2], 0.0, -x[0]], [-x[1], x[0], 0.0]])


def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a × b for 3-vectors (``np.cross`` costs ≈ 10 µs per call on small inputs)."""
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])


def damped_least_squares(jacobian: np.ndarray, rhs: np.ndarray, damping: float) -> np.ndarray:
    """Minimiser of ‖J x − rhs‖² + λ²‖x‖²: x = Jᵀ (J Jᵀ + λ² I)⁻¹ rhs.

    Solving the m×m normal equations (m = task dimension ≤ 6) is several times faster than
    ``np.linalg.pinv`` and exact for λ → 0 on full-row-rank Jacobians; λ bounds the gain
    ‖x‖/‖rhs‖ by 1/(2λ) at singularities.
    """
    m = jacobian.shape[0]
    gram = jacobian @ jacobian.T
    gram.flat[:: m + 1] += damping * damping
    return jacobian.T @ np.linalg.solve(gram, rhs)
