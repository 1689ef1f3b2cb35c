"""A user's own task or global function in the compiled tick.

The kernel is compiled once and cached; a user's ``rows`` / ``value`` function (Numba, with the
signatures of :mod:`softprio.encoding`) is compiled on its own and wrapped in a C-callable
adapter (:func:`task_adapter`, :func:`function_adapter`), whose address goes into the form's
ints. The kernel calls it through that address (:func:`call_rows`, :func:`call_value`), so
neither the kernel's cache nor its compile time depends on user code.

The adapter passes every array as a data pointer and rebuilds it with its shape from ``dims`` =
(nv, nf, n_targets, n_obstacles, len(ints), len(par)).
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable

import numpy as np
from llvmlite import ir
from numba import carray, cfunc, types
from numba.extending import intrinsic

from softprio.errors import NotCompilableError

_F = types.CPointer(types.float64)
_I = types.CPointer(types.int64)
#: C signature of a task adapter: level, q, v, pos, rot, jac, vel, drift, tgt, obs, ints, par, jm, rhs, col, dims.
TASK_SIGNATURE = types.int64(types.int64, _F, _F, _F, _F, _F, _F, _F, _F, _F, _I, _F, _F, _F, _F, _I)
#: C signature of a function adapter: q, v, pos, rot, jac, vel, tgt, obs, ints, par, grad, out (3), dims.
FUNCTION_SIGNATURE = types.void(_F, _F, _F, _F, _F, _F, _F, _F, _I, _F, _F, _F, _I)


def task_adapter(rows: Callable) -> object:
    """The C-callable adapter of a task's compiled ``rows`` (its ``.address`` goes into the ints)."""

    def adapter(level, q, v, pos, rot, jac, vel, drift, tgt, obs, ints, par, jm, rhs, col, dims):
        nv, nf, nt, no = dims[0], dims[1], dims[2], dims[3]
        return rows(
            level, carray(q, (nv,)), carray(v, (nv,)), carray(pos, (nf, 3)), carray(rot, (nf, 3, 3)),
            carray(jac, (nf, 6, nv)), carray(vel, (nf, 6)), carray(drift, (nf, 6)), carray(tgt, (nt, 6)),
            carray(obs, (no, 6)), carray(ints, (dims[4],)), carray(par, (dims[5],)), carray(jm, (6, nv)),
            carray(rhs, (6,)), carray(col, (nv,)),
        )  # fmt: skip

    return cfunc(TASK_SIGNATURE)(adapter)


def function_adapter(value: Callable) -> object:
    """The C-callable adapter of a global function's compiled ``value``."""

    def adapter(q, v, pos, rot, jac, vel, tgt, obs, ints, par, grad, out, dims):
        nv, nf, nt, no = dims[0], dims[1], dims[2], dims[3]
        g, rate, err = value(
            carray(q, (nv,)), carray(v, (nv,)), carray(pos, (nf, 3)), carray(rot, (nf, 3, 3)),
            carray(jac, (nf, 6, nv)), carray(vel, (nf, 6)), carray(tgt, (nt, 6)), carray(obs, (no, 6)),
            carray(ints, (dims[4],)), carray(par, (dims[5],)), carray(grad, (nv,)),
        )  # fmt: skip
        out[0], out[1], out[2] = g, rate, err

    return cfunc(FUNCTION_SIGNATURE)(adapter)


#: Adapters made so far, by the class whose function they wrap (kept alive: the kernel calls them).
_ADAPTERS: dict[type, object] = {}


def task_address(cls: type) -> int:
    """The address of the adapter of ``cls.rows`` (a user's task class), made once per class."""
    return _address(cls, "rows", "task", task_adapter)


def function_address(cls: type) -> int:
    """The address of the adapter of ``cls.value`` (a user's function class), made once per class."""
    return _address(cls, "value", "function", function_adapter)


def _address(cls: type, attribute: str, what: str, make: Callable) -> int:
    if cls not in _ADAPTERS:
        fn = getattr(cls, attribute, None)
        if fn is None or not hasattr(fn, "py_func"):
            raise NotCompilableError(
                f"{what} class {cls.__name__}: compiled_form() says USER but {attribute} is not a Numba function"
            )
        _ADAPTERS[cls] = make(fn)
    return _ADAPTERS[cls].address


def _pointers(context, builder, signature, args):
    """Each array argument's data pointer (other arguments as they are)."""
    out = []
    for ty, value in zip(signature.args, args, strict=True):
        if isinstance(ty, types.Array):
            out.append(context.make_array(ty)(context, builder, value).data)
        else:
            out.append(value)
    return out


def _void_call(context, builder, signature, args):
    """Code of a call to the C function at args[0] (no result) on the other arguments."""
    values = _pointers(context, builder, signature, args)
    fnty = ir.FunctionType(ir.VoidType(), [x.type for x in values[1:]])
    builder.call(builder.inttoptr(values[0], fnty.as_pointer()), values[1:])
    return context.get_dummy_value()


@intrinsic
def call_rows(typingctx, address, level, q, v, pos, rot, jac, vel, drift, tgt, obs, ints, par, jm, rhs, col, dims):
    """m = the task adapter at ``address`` called on these arrays (contiguous)."""
    sig = types.int64(address, level, q, v, pos, rot, jac, vel, drift, tgt, obs, ints, par, jm, rhs, col, dims)

    def codegen(context, builder, signature, args):
        values = _pointers(context, builder, signature, args)
        fnty = ir.FunctionType(ir.IntType(64), [x.type for x in values[1:]])
        return builder.call(builder.inttoptr(values[0], fnty.as_pointer()), values[1:])

    return sig, codegen


@intrinsic
def call_value(typingctx, address, q, v, pos, rot, jac, vel, tgt, obs, ints, par, grad, out, dims):
    """The function adapter at ``address`` called on these arrays; out = (g, ∂g/∂t, error)."""
    return types.void(address, q, v, pos, rot, jac, vel, tgt, obs, ints, par, grad, out, dims), _void_call


#: C signature of the hierarchy columns' adapter: U (nv × nt), jac (n_tasks × rows × nv), m_rows
#: (n_tasks, as floats: they sit in the kernel's float work array), damping, dims = (nv, nt,
#: n_tasks, rows).
HIERARCHY_SIGNATURE = types.void(_F, _F, _F, types.float64, _I)
_HIERARCHY: list[object] = []


def hierarchy_address() -> int:
    """The address of the C-callable adapter of
    :func:`softprio.hierarchy_columns.hierarchy_columns_compiled`, made once per process: the
    kernel calls it through this address only when a controller uses hierarchy columns, so its
    SVD and solves add nothing to the kernel's own compile time. Its first build on an
    installation takes about 11 s (said on stderr), then it loads from Numba's cache."""
    if not _HIERARCHY:
        from softprio.hierarchy_columns import hierarchy_columns_compiled

        def adapter(U, jac, m_rows, damping, dims):
            nv, nt, n_tasks, rows = dims[0], dims[1], dims[2], dims[3]
            hierarchy_columns_compiled(carray(U, (nv, nt)), carray(jac, (n_tasks, rows, nv)),
                                       carray(m_rows, (n_tasks,)).astype(np.int64), damping)  # fmt: skip

        start = time.perf_counter()
        _HIERARCHY.append(cfunc(HIERARCHY_SIGNATURE, cache=True)(adapter))
        if time.perf_counter() - start > 3.0:  # compiled here, not loaded from the cache (about 1 s)
            print(f"softprio: compiled the hierarchy columns in {time.perf_counter() - start:.1f} s (cached for later "
                  "runs)", file=sys.stderr, flush=True)  # fmt: skip
    return _HIERARCHY[0].address


@intrinsic
def call_hierarchy(typingctx, address, U, jac, m_rows, damping, dims):
    """The hierarchy columns' adapter at ``address`` called on these arrays (contiguous)."""
    return types.void(address, U, jac, m_rows, damping, dims), _void_call
