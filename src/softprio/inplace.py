"""Reading (and writing) Pinocchio's and coal's Eigen members in place from Numba.

Why: fetching one placement or one distance result from Python costs 0.5-4 µs (a wrapper
object and a copy per member), and a tick needs dozens; their memory does not move for the
life of the ``Data`` / ``GeometryData`` that owns it. Every user checks the addresses and the
layout against the Python API once, when it is built, and falls back or refuses when they
disagree.
"""

from __future__ import annotations

from numba import carray, farray, njit, types
from numba.extending import intrinsic


@intrinsic
def as_float_pointer(typingctx, address):
    """An int64 address as a float64 pointer."""

    def codegen(context, builder, signature, args):
        return builder.inttoptr(args[0], context.get_value_type(types.CPointer(types.float64)))

    return types.CPointer(types.float64)(types.int64), codegen


@njit(cache=True)
def read_placements(addresses, frame_h):
    """frame_h[k] = [R t; 0 1], read in place from SE3 entries (``data.oMf``, ``oMg``) given
    the addresses of their rotation (column-major, as Eigen stores it) and translation."""
    for k in range(addresses.shape[0]):
        R = farray(as_float_pointer(addresses[k, 0]), (3, 3))
        t = carray(as_float_pointer(addresses[k, 1]), (3,))
        for a in range(3):
            for b in range(3):
                frame_h[k, a, b] = R[a, b]
            frame_h[k, a, 3] = t[a]
            frame_h[k, 3, a] = 0.0
        frame_h[k, 3, 3] = 1.0
