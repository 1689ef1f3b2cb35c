"""Rotation helpers compiled by Numba, shared by the tasks' and functions' compiled rows:
the cross product, log₃ and its Jacobian Jlog₃ (as Pinocchio defines them)."""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True)
def cross(a, b, out):
    out[0] = a[1] * b[2] - a[2] * b[1]
    out[1] = a[2] * b[0] - a[0] * b[2]
    out[2] = a[0] * b[1] - a[1] * b[0]


@njit(cache=True)
def log3(R, w):
    """w = log₃(R) (rotation vector [rad]), as Pinocchio's ``log3``; returns θ = ‖w‖."""
    c = min(max(0.5 * (R[0, 0] + R[1, 1] + R[2, 2] - 1.0), -1.0), 1.0)
    vx, vy, vz = R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]
    # atan2(sin θ, cos θ), with ‖v‖ = 2 sin θ: accurate at 0 and at π, where arccos is not.
    theta = np.arctan2(0.5 * np.sqrt(vx * vx + vy * vy + vz * vz), c)
    if theta < 1e-4:  # θ/(2 sin θ) by its series
        f = 0.5 * (1.0 + theta * theta / 6.0 + 7.0 * theta**4 / 360.0)
        w[0], w[1], w[2] = f * vx, f * vy, f * vz
    elif theta < np.pi - 1e-3:
        f = theta / (2.0 * np.sin(theta))
        w[0], w[1], w[2] = f * vx, f * vy, f * vz
    else:  # near π the antisymmetric part vanishes: the axis comes from R = c I + (1 − c) a aᵀ + sin θ [a]×
        v = (vx, vy, vz)
        for a in range(3):
            w[a] = np.sqrt(max((R[a, a] - c) / (1.0 - c), 0.0))
        big = 0 if w[0] >= w[1] and w[0] >= w[2] else (1 if w[1] >= w[2] else 2)
        if v[big] < 0.0:
            w[big] = -w[big]
        for a in range(3):
            if a != big:  # R_ab + R_ba = 2 (1 − c) a_a a_b fixes the relative signs
                w[a] = (R[a, big] + R[big, a]) / (2.0 * (1.0 - c) * w[big])
        norm = np.sqrt(w[0] * w[0] + w[1] * w[1] + w[2] * w[2])
        for a in range(3):
            w[a] *= theta / norm
    return theta


@njit(cache=True)
def jlog3(theta, w, out):
    """Pinocchio's ``Jlog3`` at a rotation with log w: I + ½[w]× + k [w]×², with
    k = 1/θ² − (1 + cos θ)/(2 θ sin θ)."""
    if theta < 1e-4:
        k = 1.0 / 12.0 + theta * theta / 720.0
    else:
        k = 1.0 / (theta * theta) - (1.0 + np.cos(theta)) / (2.0 * theta * np.sin(theta))
    s = np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])
    s2 = s @ s
    for a in range(3):
        for b in range(3):
            out[a, b] = (1.0 if a == b else 0.0) + 0.5 * s[a, b] + k * s2[a, b]
