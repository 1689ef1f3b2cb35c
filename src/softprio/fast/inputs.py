"""The compiled tick's inputs: the tracked frames' kinematics from Pinocchio's joint Jacobians,
the obstacles of a collision batch from the scene buffer, and a finiteness check."""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True)
def frame_kinematics(v, jw, djw, frame_h, support, pos, rot, jac, vel, drift):
    """LOCAL_WORLD_ALIGNED Jacobians, velocities and J̇q̇ of the tracked frames, from
    Pinocchio's world-frame joint Jacobians J_w, J̇_w (``data.J``, ``data.dJ``) and the
    frame placements: with p the frame origin, J_lin = J_w,lin − [p]× J_w,ang over the
    frame's supporting joints, and J̇q̇ = J̇_w q̇ − ṗ × ω − p × (J̇_w,ang q̇) (linear part)."""
    nf, nv = support.shape
    for k in range(nf):
        for a in range(3):
            pos[k, a] = frame_h[k, a, 3]
            for b in range(3):
                rot[k, a, b] = frame_h[k, a, b]
        px, py, pz = pos[k, 0], pos[k, 1], pos[k, 2]
        wv = np.zeros(3)  # ω = J_ang q̇
        av = np.zeros(6)  # J̇_w q̇
        for c in range(nv):
            if support[k, c] == 0.0:
                for a in range(6):
                    jac[k, a, c] = 0.0
                continue
            lx, ly, lz = jw[0, c], jw[1, c], jw[2, c]
            wx, wy, wz = jw[3, c], jw[4, c], jw[5, c]
            # J_lin = J_w,lin − p × J_w,ang
            jac[k, 0, c] = lx - (py * wz - pz * wy)
            jac[k, 1, c] = ly - (pz * wx - px * wz)
            jac[k, 2, c] = lz - (px * wy - py * wx)
            jac[k, 3, c], jac[k, 4, c], jac[k, 5, c] = wx, wy, wz
            for a in range(3):
                wv[a] += jw[3 + a, c] * v[c]
            for a in range(6):
                av[a] += djw[a, c] * v[c]
        for a in range(6):
            s = 0.0
            for c in range(nv):
                s += jac[k, a, c] * v[c]
            vel[k, a] = s
        pdx, pdy, pdz = vel[k, 0], vel[k, 1], vel[k, 2]
        drift[k, 0] = av[0] - (pdy * wv[2] - pdz * wv[1]) - (py * av[5] - pz * av[4])
        drift[k, 1] = av[1] - (pdz * wv[0] - pdx * wv[2]) - (pz * av[3] - px * av[5])
        drift[k, 2] = av[2] - (pdx * wv[1] - pdy * wv[0]) - (px * av[4] - py * av[3])
        drift[k, 3], drift[k, 4], drift[k, 5] = av[3], av[4], av[5]


@njit(cache=True)
def all_finite(a, b, c, d):
    """True when every entry of the four arrays is finite."""
    for x in (a.ravel(), b.ravel(), c.ravel(), d.ravel()):
        for i in range(x.size):
            if not np.isfinite(x[i]):
                return False
    return True


@njit(cache=True)
def gather_obstacles(buffer, rows, slot, measured, velocities, centres, indices, far):
    """A collision batch's obstacles from the loaded scene buffer: measured[k] = buffer[rows[k]]
    (measured's last row, a body at rest for self-collision pairs, is kept), each pair's
    obstacle velocity velocities[i] = measured[slot[i], 3:], and the positions written to
    ``centres[indices[k]]`` (the collision model's obstacle centres). Returns the largest
    absolute position entry, NaN if any is NaN; velocities and centres are written only when it
    is at most ``far`` [m]."""
    for k in range(rows.size):
        for c in range(6):
            measured[k, c] = buffer[rows[k], c]
    reach = 0.0
    for k in range(measured.shape[0]):
        for c in range(3):
            x = abs(measured[k, c])
            if x != x:
                return np.nan
            reach = max(reach, x)
    if reach > far:
        return reach
    for i in range(slot.size):
        for c in range(3):
            velocities[i, c] = measured[slot[i], 3 + c]
    for k in range(indices.size):
        for c in range(3):
            centres[indices[k], c] = measured[k, c]
    return reach
