"""Torque level in the compiled tick: the effort rows M U α within ±τ_max − h, and τ = M q̈ + h."""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True)
def torque_rows(mass, nle, damping, v, U, tau, A, G, bl, bu, row, nt, bias):
    """The effort rows at torque level, in place: h = nle + D q̇ (``bias``), then for each joint
    i the row r = ``row`` + i of M U (A), of M (G) and the bounds −τ_max − h ≤ · ≤ τ_max − h
    (bl, bu, after the nt weight bounds), as ``SoftPriorityController.torque_rows`` gives them."""
    nv = v.size
    for i in range(nv):
        bias[i] = nle[i] + damping[i] * v[i]
        for c in range(U.shape[1]):
            s = 0.0
            for j in range(nv):
                s += mass[i, j] * U[j, c]
            A[row + i, c] = s
        for j in range(nv):
            G[row + i, j] = mass[i, j]
        bl[nt + row + i] = -tau[i] - bias[i]
        bu[nt + row + i] = tau[i] - bias[i]


@njit(cache=True)
def inverse_dynamics(mass, acceleration, bias):
    """τ = M q̈ + h [N·m] (a new array)."""
    nv = bias.size
    tau = np.empty(nv)
    for i in range(nv):
        s = bias[i]
        for j in range(nv):
            s += mass[i, j] * acceleration[j]
        tau[i] = s
    return tau
