"""QP backends for the weight tuner: DAQP called natively, or any qpsolvers backend.

All backends solve  min ½ xᵀHx + fᵀx  s.t.  lb ≤ x ≤ ub,  lower ≤ A x ≤ upper
and return (x or None when infeasible/failed, iterations, solve time [s]).
"""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np

from softprio.errors import SolverError

#: DAQP exit flags that mean "solution found" (1 optimal, 2 soft-constraint optimal).
_DAQP_OK = (1, 2)
_INF = 1e30

Backend = Callable[
    [np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray],
    tuple[np.ndarray | None, int, float],
]


#: A backend that also returns the rows' multipliers λ (m,), DAQP's sign convention (> 0 on an
#: active upper bound, < 0 on an active lower one): (x or None, λ or None, iterations, time [s]).
DualBackend = Callable[
    [np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray],
    tuple[np.ndarray | None, np.ndarray | None, int, float],
]


def solve_daqp(H, f, A, lower, upper, lb, ub):
    """DAQP: the first n bounds are simple bounds on x, the rest rows of A."""
    x, _, iterations, elapsed = solve_daqp_with_duals(H, f, A, lower, upper, lb, ub)
    return x, iterations, elapsed


def solve_daqp_with_duals(H, f, A, lower, upper, lb, ub):
    """:func:`solve_daqp` with the rows' multipliers (:data:`DualBackend`)."""
    import daqp

    n = f.size
    bu = np.concatenate([ub, np.minimum(upper, _INF)])
    bl = np.concatenate([lb, np.maximum(lower, -_INF)])
    sense = np.zeros(bu.size, dtype=np.int32)
    sense[n:][lower == upper] = 5  # equality rows
    start = time.perf_counter()
    x, _, flag, info = daqp.solve(H, f, np.ascontiguousarray(A), bu, bl, sense)
    elapsed = time.perf_counter() - start
    if flag not in _DAQP_OK:
        return None, None, int(info.get("iterations", 0)), elapsed
    lam = np.array(info["lam"], dtype=float)[n:]
    return np.array(x, dtype=float), lam, int(info.get("iterations", 0)), elapsed


def with_duals(backend: Backend) -> DualBackend | None:
    """The multiplier-returning form of ``backend``, if it has one (DAQP, Python or native)."""
    if backend is solve_daqp:
        return solve_daqp_with_duals
    return getattr(backend, "with_duals", None)


def make_qpsolvers_backend(name: str) -> Backend:
    """A backend that calls ``qpsolvers.solve_qp(..., solver=name)``."""
    import qpsolvers

    if name not in qpsolvers.available_solvers:
        raise SolverError(f"QP solver {name!r} is not available; installed: {sorted(qpsolvers.available_solvers)}")

    def solve(H, f, A, lower, upper, lb, ub):
        eq = lower == upper
        up_rows = ~eq & np.isfinite(upper)
        lo_rows = ~eq & np.isfinite(lower)
        G = np.vstack([A[up_rows], -A[lo_rows]])
        h = np.concatenate([upper[up_rows], -lower[lo_rows]])
        start = time.perf_counter()
        x = qpsolvers.solve_qp(
            H,
            f,
            G if G.size else None,
            h if h.size else None,
            A[eq] if eq.any() else None,
            upper[eq] if eq.any() else None,
            lb=lb,
            ub=ub,
            solver=name,
        )
        elapsed = time.perf_counter() - start
        if x is None or not np.all(np.isfinite(x)):
            return None, 0, elapsed
        return np.array(x, dtype=float), 0, elapsed  # copy: some backends reuse buffers

    return solve


def get_backend(name: str) -> Backend:
    """``daqp`` (native, the default) or the name of any installed qpsolvers backend."""
    if name == "daqp":
        return solve_daqp
    return make_qpsolvers_backend(name)
