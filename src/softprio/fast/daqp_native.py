"""DAQP's C entry point, called from compiled code without the Python wrapper.

Why: for the tuning QP of a UR5 tick DAQP's own setup + solve take ≈ 3 µs, ``daqp.solve``
≈ 9 µs: the rest is argument parsing and building the result tuple, the ``info`` dict and
the multiplier array. Here the problem, settings and result are C structs built once around
the compiled controller's preallocated arrays, and a Numba function calls
``daqp_quadprog(result, problem, settings)`` — the function ``daqp.solve`` itself calls.

The struct layouts are those of DAQP 0.11's ``types.h`` / ``api.h`` (declared below with
ctypes, so alignment is the platform's). They are not a published ABI, so :func:`load`
enables this path only for the DAQP versions whose layout was checked, and only after a
self-test agrees with ``daqp.solve``; otherwise it returns None and callers use
``daqp.solve``.
"""

from __future__ import annotations

import ctypes
import functools
import time
from importlib import metadata

import numpy as np
from llvmlite import ir
from numba import njit, types
from numba.extending import intrinsic

from softprio.fast.kernel import finish

#: Bounds beyond this magnitude are infinite (as softprio.tuners.solvers gives them to DAQP).
_INF = 1e30
#: DAQP versions whose struct layout matches the declarations below.
CHECKED_VERSIONS = ("0.11.",)


class _Problem(ctypes.Structure):
    _fields_ = [
        ("n", ctypes.c_int),
        ("m", ctypes.c_int),
        ("ms", ctypes.c_int),
        ("H", ctypes.c_void_p),
        ("f", ctypes.c_void_p),
        ("A", ctypes.c_void_p),
        ("bupper", ctypes.c_void_p),
        ("blower", ctypes.c_void_p),
        ("sense", ctypes.c_void_p),
        ("break_points", ctypes.c_void_p),
        ("nh", ctypes.c_int),
        ("problem_type", ctypes.c_int),
    ]


class _Settings(ctypes.Structure):
    _fields_ = [
        ("primal_tol", ctypes.c_double),
        ("dual_tol", ctypes.c_double),
        ("zero_tol", ctypes.c_double),
        ("pivot_tol", ctypes.c_double),
        ("progress_tol", ctypes.c_double),
        ("cycle_tol", ctypes.c_int),
        ("iter_limit", ctypes.c_int),
        ("fval_bound", ctypes.c_double),
        ("eps_prox", ctypes.c_double),
        ("eta_prox", ctypes.c_double),
        ("rho_soft", ctypes.c_double),
        ("rel_subopt", ctypes.c_double),
        ("abs_subopt", ctypes.c_double),
        ("sing_tol", ctypes.c_double),
        ("refactor_tol", ctypes.c_double),
        ("time_limit", ctypes.c_double),
        ("w_soft", ctypes.c_double),
        ("eq_reduction", ctypes.c_int),
        ("presolve", ctypes.c_int),
    ]


class _Result(ctypes.Structure):
    _fields_ = [
        ("x", ctypes.c_void_p),
        ("lam", ctypes.c_void_p),
        ("fval", ctypes.c_double),
        ("soft_slack", ctypes.c_double),
        ("exitflag", ctypes.c_int),
        ("iter", ctypes.c_int),
        ("nodes", ctypes.c_int),
        ("solve_time", ctypes.c_double),
        ("setup_time", ctypes.c_double),
    ]


class NativeQP:
    """One QP shape bound to fixed arrays: ``solve()`` solves whatever they hold now.

    ``H`` (n×n), ``f`` (n), ``A`` (m_A×n), ``bupper``/``blower`` (n + m_A: n simple bounds
    first), ``sense`` (int32, n + m_A) must stay alive and in place (C-contiguous, float64);
    the solution goes to ``x``. The objects own the C structs that point at them.
    """

    def __init__(self, lib: ctypes.CDLL, H, f, A, bupper, blower, sense) -> None:
        n, m = f.size, bupper.size
        for name, arr, dtype in (("H", H, np.float64), ("f", f, np.float64), ("A", A, np.float64),
                                 ("bupper", bupper, np.float64), ("blower", blower, np.float64),
                                 ("sense", sense, np.int32)):  # fmt: skip
            if arr.dtype != dtype or not arr.flags.c_contiguous:
                raise ValueError(f"DAQP native: {name} must be a C-contiguous {np.dtype(dtype).name} array")
        if H.shape != (n, n) or A.shape != (m - n, n) or blower.size != m or sense.size != m:
            raise ValueError("DAQP native: inconsistent QP shapes")
        self._keep = (H, f, A, bupper, blower, sense)
        self.x = np.zeros(n)
        self.lam = np.zeros(max(m, 1))
        self.problem = _Problem(
            n, m, n, H.ctypes.data, f.ctypes.data, A.ctypes.data if A.size else None,
            bupper.ctypes.data, blower.ctypes.data, sense.ctypes.data, None, 0, 0,
        )  # fmt: skip
        self.settings = _Settings()
        lib.daqp_default_settings(ctypes.byref(self.settings))
        self.result = _Result(self.x.ctypes.data, self.lam.ctypes.data)
        #: (result, problem, settings, daqp_quadprog) addresses for :func:`quadprog`.
        self.addresses = np.array(
            [ctypes.addressof(self.result), ctypes.addressof(self.problem), ctypes.addressof(self.settings),
             ctypes.cast(lib.daqp_quadprog, ctypes.c_void_p).value],
            dtype=np.uint64,
        )  # fmt: skip
        #: Views of the result's exit flag and iteration count (written by the solve).
        self.flag_iter = np.ctypeslib.as_array(
            (ctypes.c_int * 2).from_address(ctypes.addressof(self.result) + _Result.exitflag.offset)
        )

    def solve(self) -> tuple[int, int]:
        """(exit flag, iterations); the solution is in ``x``."""
        quadprog(self.addresses)
        return int(self.flag_iter[0]), int(self.flag_iter[1])

    def solve_and_mix(self, columns: np.ndarray, alpha: np.ndarray, command: np.ndarray) -> tuple[int, int]:
        """:meth:`solve`, then on success α = clip(x, 0, 1) and command = columns α (as
        :func:`softprio.fast.kernel.finish`), in one compiled call."""
        solve_and_mix(self.addresses, self.flag_iter, self.x, columns, alpha, command)
        return int(self.flag_iter[0]), int(self.flag_iter[1])


class NativeBackend:
    """:func:`softprio.tuners.solvers.solve_daqp`'s answer through the C entry point, on buffers
    kept per problem shape (the escape and relaxed QPs of an infeasible tick: the same data reach
    the same ``daqp_quadprog``, without ``daqp.solve``'s wrapper and allocations)."""

    def __init__(self, lib: ctypes.CDLL) -> None:
        self._lib = lib
        self._qps: dict[tuple[int, int], NativeQP] = {}

    def __call__(self, H, f, A, lower, upper, lb, ub):
        qp, flag, iterations, elapsed = self._solve(H, f, A, lower, upper, lb, ub)
        if flag not in (1, 2):
            return None, iterations, elapsed
        return qp.x.copy(), iterations, elapsed

    def with_duals(self, H, f, A, lower, upper, lb, ub):
        """As a call, plus the rows' multipliers (m,) (:data:`softprio.tuners.solvers.DualBackend`)."""
        qp, flag, iterations, elapsed = self._solve(H, f, A, lower, upper, lb, ub)
        if flag not in (1, 2):
            return None, None, iterations, elapsed
        return qp.x.copy(), qp.lam[f.size:f.size + A.shape[0]].copy(), iterations, elapsed

    def _solve(self, H, f, A, lower, upper, lb, ub) -> tuple[NativeQP, int, int, float]:
        n, m = f.size, A.shape[0]
        qp = self._qps.get((n, m))
        if qp is None:
            buffers = (np.zeros((n, n)), np.zeros(n), np.zeros((m, n)), np.zeros(n + m), np.zeros(n + m),
                       np.zeros(n + m, dtype=np.int32))  # fmt: skip
            qp = self._qps[(n, m)] = NativeQP(self._lib, *buffers)
        Hb, fb, Ab, bu, bl, sense = qp._keep
        Hb[:], fb[:], Ab[:] = H, f, A
        bu[:n], bl[:n] = ub, lb
        np.minimum(upper, _INF, out=bu[n:])
        np.maximum(lower, -_INF, out=bl[n:])
        sense[:] = 0
        sense[n:][lower == upper] = 5  # equality rows, as solve_daqp
        start = time.perf_counter()
        flag, iterations = qp.solve()
        return qp, flag, iterations, time.perf_counter() - start


@functools.lru_cache(maxsize=1)
def _library() -> ctypes.CDLL | None:
    try:
        version = metadata.version("daqp")
    except metadata.PackageNotFoundError:  # pragma: no cover - daqp is a dependency
        return None
    if not version.startswith(CHECKED_VERSIONS):
        return None
    import daqp

    lib = ctypes.CDLL(daqp.__file__)
    lib.daqp_quadprog.argtypes = [ctypes.c_uint64] * 3
    lib.daqp_quadprog.restype = None
    lib.daqp_default_settings.argtypes = [ctypes.c_void_p]
    lib.daqp_default_settings.restype = None
    return lib


@intrinsic
def _call_quadprog(typingctx, function, result, problem, settings):
    """daqp_quadprog(result, problem, settings) through its address: the address is data, so the
    compiled callers are cached on disk like the rest of the tick."""
    sig = types.void(function, result, problem, settings)

    def codegen(context, builder, signature, args):
        fnty = ir.FunctionType(ir.VoidType(), [ir.IntType(64)] * 3)
        builder.call(builder.inttoptr(args[0], fnty.as_pointer()), args[1:])
        return context.get_dummy_value()

    return sig, codegen


@njit(cache=True)
def quadprog(addresses):
    """daqp_quadprog on the structs at addresses[:3] (:attr:`NativeQP.addresses`)."""
    _call_quadprog(addresses[3], addresses[0], addresses[1], addresses[2])


@njit(cache=True)
def solve_and_mix(addresses, flag_iter, x, columns, alpha, command):
    """:func:`quadprog`, then on success α = clip(x, 0, 1) and command = columns α."""
    quadprog(addresses)
    if flag_iter[0] == 1 or flag_iter[0] == 2:
        finish(x, columns, alpha, command)


def _self_test(lib: ctypes.CDLL) -> bool:
    """Solve a small bounded, constrained QP natively and with ``daqp.solve``; same answer?"""
    import daqp

    H = np.array([[2.0, 0.5, 0.0], [0.5, 1.0, 0.1], [0.0, 0.1, 3.0]])
    f = np.array([-1.0, 0.4, -2.0])
    A = np.array([[1.0, 1.0, 1.0], [1.0, -1.0, 0.5]])
    bu = np.array([1.0, 1.0, 0.5, 1.2, 0.3])
    bl = np.array([0.0, 0.0, 0.0, -1e30, -0.3])
    sense = np.zeros(5, dtype=np.int32)
    qp = NativeQP(lib, H, f, A, bu, bl, sense)
    flag, _ = qp.solve()
    x_ref, _, flag_ref, _ = daqp.solve(H, f, A, bu.copy(), bl.copy(), np.zeros(5, dtype=np.int32))
    return flag == flag_ref == 1 and bool(np.allclose(qp.x, x_ref, atol=1e-12))


@functools.lru_cache(maxsize=1)
def load() -> ctypes.CDLL | None:
    """DAQP's library when the native path is safe to use here, else None."""
    lib = _library()
    if lib is None or not _self_test(lib):
        return None
    return lib
