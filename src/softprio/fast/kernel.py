"""The compiled part of a control tick: everything after the kinematics pass, up to the QP.

Why compiled: in plain NumPy each small array operation costs ≈ 1 µs on this class of
machine and a tick needs ~100 of them (≈ 450 µs measured); one Numba call does the same
arithmetic in a few µs. The math is exactly that of the reference classes
(:mod:`softprio.tasks`, :mod:`softprio.objectives`, :mod:`softprio.limits`,
:class:`softprio.tuners.QPTuner`), which stay the readable definition; the tests check
that both give the same α and command to 1e-9.

Encodings (built by :mod:`softprio.fast.encode`):
- task_i[i] = (type, frame slot, object index, axis); task_f[i] = (k_p, k_d, λ, distance, d_x, d_y, d_z)
- fun_i[j] = (type, frame slot, object index, axis);
  fun_f[j] = (weight or gain, form (0 norm, 1 half-squared), bound, equality flag, n_x, n_y, n_z, inflation)
"""

from __future__ import annotations

import numpy as np
from numba import njit

TASK_POSITION, TASK_AXIS, TASK_POSTURE, TASK_REPULSION, TASK_DAMPING, TASK_GAZE = 0, 1, 2, 3, 4, 5
FUN_DISTANCE, FUN_ALIGNMENT, FUN_CLEARANCE, FUN_SEGMENT, FUN_GAZE = 0, 1, 2, 3, 4
BIG = 1e30


@njit(cache=True, fastmath=False)
def _dls_column(jac, m, rhs, damping, out):
    """out = −Jᵀ (J Jᵀ + λ² I)⁻¹ rhs for an m×nv J (m ≤ 3), by Cholesky."""
    nv = jac.shape[1]
    g = np.zeros((3, 3))
    for a in range(m):
        for b in range(a + 1):
            s = 0.0
            for c in range(nv):
                s += jac[a, c] * jac[b, c]
            g[a, b] = s
        g[a, a] += damping * damping
    # Cholesky g = L Lᵀ (lower, in place), then two triangular solves.
    for a in range(m):
        for b in range(a + 1):
            s = g[a, b]
            for c in range(b):
                s -= g[a, c] * g[b, c]
            if a == b:
                g[a, a] = np.sqrt(s)
            else:
                g[a, b] = s / g[b, b]
    y = np.zeros(3)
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
    for c in range(nv):
        s = 0.0
        for a in range(m):
            s += jac[a, c] * y[a]
        out[c] = -s


@njit(cache=True)
def _cross(a, b, out):
    out[0] = a[1] * b[2] - a[2] * b[1]
    out[1] = a[2] * b[0] - a[0] * b[2]
    out[2] = a[0] * b[1] - a[1] * b[0]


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
def _gaze_rows(level, kd, kp, ax, p, jac, vel, drift, tgt, v, jm, rhs):
    """J (into jm) and the law's right-hand side (into rhs) of :class:`GazeTask`."""
    nv = v.size
    r = tgt[:3] - p
    rho = max(np.sqrt(r[0] * r[0] + r[1] * r[1] + r[2] * r[2]), 1e-6)
    u = r / rho
    pr = np.zeros((3, 3))
    for a in range(3):
        for b in range(3):
            pr[a, b] = ((1.0 if a == b else 0.0) - u[a] * u[b]) / rho
    tmp = np.zeros(3)
    for c in range(nv):
        _cross(ax, jac[3:, c], tmp)
        for a in range(3):
            jm[a, c] = -tmp[a] + pr[a, 0] * jac[0, c] + pr[a, 1] * jac[1, c] + pr[a, 2] * jac[2, c]
    r_dot = tgt[3:] - vel[:3]
    u_dot = pr @ r_dot
    rho_dot = u[0] * r_dot[0] + u[1] * r_dot[1] + u[2] * r_dot[2]
    udr = u_dot[0] * r_dot[0] + u_dot[1] * r_dot[1] + u_dot[2] * r_dot[2]
    w = vel[3:]
    wa, wwa, a_dw = np.zeros(3), np.zeros(3), np.zeros(3)
    _cross(w, ax, wa)
    _cross(w, wa, wwa)
    _cross(ax, drift[3:], a_dw)
    los_drift = pr @ drift[:3]
    de_dt = -(pr @ tgt[3:])
    for a in range(3):
        e = ax[a] - u[a]
        if level == 0:
            jv = 0.0
            for c in range(nv):
                jv += jm[a, c] * v[c]
            d = -a_dw[a] + wwa[a] + los_drift[a] + (2.0 * rho_dot * u_dot[a] + udr * u[a]) / rho
            rhs[a] = d + kd * (jv + de_dt[a]) + kp * e
        else:
            rhs[a] = kp * e + de_dt[a]


@njit(cache=True)
def _task_columns(level, q, v, pos, rot, jac, vel, drift, tgt, obs, task_i, task_f, post_ref, post_mask, U):
    nv, nt = U.shape
    jm = np.zeros((3, nv))
    rhs = np.zeros(3)
    col = np.zeros(nv)
    tmp = np.zeros(3)
    tmp2 = np.zeros(3)
    for i in range(nt):
        kind, k, obj, axis = task_i[i, 0], task_i[i, 1], task_i[i, 2], task_i[i, 3]
        kp, kd, lam = task_f[i, 0], task_f[i, 1], task_f[i, 2]
        if kind == TASK_POSTURE:
            for c in range(nv):
                err = q[c] - post_ref[i, c]
                if level == 0:
                    U[c, i] = -post_mask[i, c] * (kd * v[c] + kp * err)
                else:
                    U[c, i] = -post_mask[i, c] * kp * err
            continue
        if kind == TASK_DAMPING:
            for c in range(nv):
                U[c, i] = -kd * v[c] if level == 0 else 0.0
            continue
        m = 3
        if kind == TASK_POSITION:
            for a in range(3):
                for c in range(nv):
                    jm[a, c] = jac[k, a, c]
                e = pos[k, a] - tgt[obj, a]
                de_dt = -tgt[obj, 3 + a]
                if level == 0:
                    jv = 0.0
                    for c in range(nv):
                        jv += jac[k, a, c] * v[c]
                    rhs[a] = drift[k, a] + kd * (jv + de_dt) + kp * e
                else:
                    rhs[a] = kp * e + de_dt
        elif kind == TASK_AXIS:
            ax = rot[k, :, axis]
            for c in range(nv):
                _cross(ax, jac[k, 3:, c], tmp)
                for a in range(3):
                    jm[a, c] = -tmp[a]
            w = vel[k, 3:]
            _cross(w, ax, tmp)
            _cross(w, tmp, tmp2)  # ω × (ω × a)
            _cross(ax, drift[k, 3:], tmp)
            for a in range(3):
                e = ax[a] - task_f[i, 4 + a]
                if level == 0:
                    jv = 0.0
                    for c in range(nv):
                        jv += jm[a, c] * v[c]
                    rhs[a] = (-tmp[a] + tmp2[a]) + kd * jv + kp * e
                else:
                    rhs[a] = kp * e
        elif kind == TASK_GAZE:
            _gaze_rows(level, kd, kp, rot[k, :, axis], pos[k], jac[k], vel[k], drift[k], tgt[obj], v, jm, rhs)
        else:  # TASK_REPULSION
            m = 1
            d2 = 0.0
            for a in range(3):
                tmp[a] = pos[k, a] - obs[obj, a]
                d2 += tmp[a] * tmp[a]
            d = np.sqrt(d2)
            if d >= task_f[i, 3]:
                for c in range(nv):
                    U[c, i] = 0.0
                continue
            dd = max(d, 1e-9)
            for a in range(3):
                tmp[a] /= dd
            jn_v, n_drift, uu, nu, n_vo = 0.0, 0.0, 0.0, 0.0, 0.0
            for c in range(nv):
                s = 0.0
                for a in range(3):
                    s += tmp[a] * jac[k, a, c]
                jm[0, c] = s
                jn_v += s * v[c]
            for a in range(3):
                u = vel[k, a] - obs[obj, 3 + a]
                n_drift += tmp[a] * drift[k, a]
                uu += u * u
                nu += tmp[a] * u
                n_vo += tmp[a] * obs[obj, 3 + a]
            e = min(d - task_f[i, 3], 0.0)
            if level == 0:
                rhs[0] = (n_drift + (uu - nu * nu) / dd) + kd * (jn_v - n_vo) + kp * e
            else:
                rhs[0] = kp * e - n_vo
        _dls_column(jm[:m], m, rhs, lam, col)
        for c in range(nv):
            U[c, i] = col[c]


@njit(cache=True)
def _evaluate(kind, k, obj, axis, form, nd, pos, rot, jac, tgt, obs, grad):
    """Value, ∂g/∂t and reported error of a global function; ∂g/∂q written into grad.
    For FUN_SEGMENT, ``axis`` is the second frame's slot and nd[0] the capsule radius."""
    nv = grad.size
    if kind == FUN_SEGMENT:
        ab = pos[axis] - pos[k]
        ao = obs[obj, :3] - pos[k]
        denom = ab[0] * ab[0] + ab[1] * ab[1] + ab[2] * ab[2]
        s = 0.0 if denom < 1e-18 else min(max((ao[0] * ab[0] + ao[1] * ab[1] + ao[2] * ab[2]) / denom, 0.0), 1.0)
        dx = pos[k, 0] + s * ab[0] - obs[obj, 0]
        dy = pos[k, 1] + s * ab[1] - obs[obj, 1]
        dz = pos[k, 2] + s * ab[2] - obs[obj, 2]
        d = np.sqrt(dx * dx + dy * dy + dz * dz)
        inv = 1.0 / max(d, 1e-12)
        nx, ny, nz = dx * inv, dy * inv, dz * inv
        for c in range(nv):
            ja = nx * jac[k, 0, c] + ny * jac[k, 1, c] + nz * jac[k, 2, c]
            jb = nx * jac[axis, 0, c] + ny * jac[axis, 1, c] + nz * jac[axis, 2, c]
            grad[c] = -((1.0 - s) * ja + s * jb)
        rate = nx * obs[obj, 3] + ny * obs[obj, 4] + nz * obs[obj, 5]
        return -(d - nd[0]), rate, d - nd[0]
    if kind == FUN_GAZE:  # g = −aᵀu (GazeAlignment)
        ax = rot[k, :, axis]
        r = tgt[obj, :3] - pos[k]
        rho = max(np.sqrt(r[0] * r[0] + r[1] * r[1] + r[2] * r[2]), 1e-6)
        u = r / rho
        au = ax[0] * u[0] + ax[1] * u[1] + ax[2] * u[2]
        perp = (ax - au * u) / rho
        cx = ax[1] * u[2] - ax[2] * u[1]
        cy = ax[2] * u[0] - ax[0] * u[2]
        cz = ax[0] * u[1] - ax[1] * u[0]
        for c in range(nv):
            grad[c] = -(cx * jac[k, 3, c] + cy * jac[k, 4, c] + cz * jac[k, 5, c]) + (
                perp[0] * jac[k, 0, c] + perp[1] * jac[k, 1, c] + perp[2] * jac[k, 2, c]
            )
        rate = -(perp[0] * tgt[obj, 3] + perp[1] * tgt[obj, 4] + perp[2] * tgt[obj, 5])
        return -au, rate, 1.0 - au
    if kind == FUN_ALIGNMENT:
        ax = rot[k, :, axis]
        cx = ax[1] * nd[2] - ax[2] * nd[1]
        cy = ax[2] * nd[0] - ax[0] * nd[2]
        cz = ax[0] * nd[1] - ax[1] * nd[0]
        for c in range(nv):
            grad[c] = cx * jac[k, 3, c] + cy * jac[k, 4, c] + cz * jac[k, 5, c]
        value = ax[0] * nd[0] + ax[1] * nd[1] + ax[2] * nd[2]
        return value, 0.0, 1.0 + value
    src = tgt if kind == FUN_DISTANCE else obs
    dx = pos[k, 0] - src[obj, 0]
    dy = pos[k, 1] - src[obj, 1]
    dz = pos[k, 2] - src[obj, 2]
    d = np.sqrt(dx * dx + dy * dy + dz * dz)
    if kind == FUN_DISTANCE:
        if form == 0.0:
            s = 1.0 / d if d > 1e-12 else 0.0
            value = d
        else:
            s = 1.0
            value = 0.5 * d * d
        gx, gy, gz = dx * s, dy * s, dz * s
        rate = -(gx * src[obj, 3] + gy * src[obj, 4] + gz * src[obj, 5])
    else:  # clearance: g = −d
        s = 1.0 / max(d, 1e-12)
        gx, gy, gz = -dx * s, -dy * s, -dz * s
        value = -d
        rate = -(gx * src[obj, 3] + gy * src[obj, 4] + gz * src[obj, 5])
    for c in range(nv):
        grad[c] = gx * jac[k, 0, c] + gy * jac[k, 1, c] + gz * jac[k, 2, c]
    return value, rate, d


@njit(cache=True)
def _block(A, bl, bu, row, n, U, scale, lo, up):
    nv, nt = U.shape
    for j in range(nv):
        for i in range(nt):
            A[row + j, i] = U[j, i] * scale
        bl[n + row + j] = max(lo[j], -BIG)
        bu[n + row + j] = min(up[j], BIG)
    return row + nv


#: Return codes of :func:`tick_kernel`.
OK, BAD_STATE, BAD_SCENE = 0, 1, 2


@njit(cache=True)
def tick_kernel(
    level, dt, q, v, jw, djw, frame_h, support, pos, rot, jac, vel, drift, tgt, obs,
    task_i, task_f, post_ref, post_mask, obj_i, obj_f, con_i, con_f,
    lim_flags, q_min, q_max, v_max, a_max, q_rule, q_fixed, smoothing, alpha_prev,
    U, cost, A, bl, bu, H, f, obj_out, con_out,
):  # fmt: skip
    """Fill U, the QP (H, f, A, bl, bu in DAQP's layout: n simple bounds first) and the
    per-function outputs obj_out[j] = (value, error), con_out[j] = (value, margin).
    Returns OK, or BAD_STATE / BAD_SCENE (then nothing is written) for non-finite input."""
    nv, nt = U.shape
    if not all_finite(q, v, q, v):
        return BAD_STATE
    if not all_finite(tgt, obs, tgt, obs):
        return BAD_SCENE
    frame_kinematics(v, jw, djw, frame_h, support, pos, rot, jac, vel, drift)
    _task_columns(level, q, v, pos, rot, jac, vel, drift, tgt, obs, task_i, task_f, post_ref, post_mask, U)
    grad = np.zeros(nv)
    total = np.zeros(nv)
    for j in range(obj_i.shape[0]):
        value, _, err = _evaluate(obj_i[j, 0], obj_i[j, 1], obj_i[j, 2], obj_i[j, 3], obj_f[j, 1], obj_f[j, 4:7],
                                  pos, rot, jac, tgt, obs, grad)  # fmt: skip
        obj_out[j, 0] = value
        obj_out[j, 1] = err
        for c in range(nv):
            total[c] += obj_f[j, 0] * grad[c]
    for i in range(nt):
        s = 0.0
        for c in range(nv):
            s += total[c] * U[c, i]
        cost[i] = dt * s
    n = nt
    for i in range(n):
        bl[i] = 0.0
        bu[i] = 1.0
    row = 0
    for j in range(con_i.shape[0]):
        value, rate, _ = _evaluate(con_i[j, 0], con_i[j, 1], con_i[j, 2], con_i[j, 3], con_f[j, 1], con_f[j, 4:7],
                                   pos, rot, jac, tgt, obs, grad)  # fmt: skip
        gain, bound, equality = con_f[j, 0], con_f[j, 2], con_f[j, 3] != 0.0
        rhs = -gain * (value - (bound - con_f[j, 7])) - rate
        scale = dt if level == 0 else 1.0
        if level == 0:
            for c in range(nv):
                rhs -= grad[c] * v[c]
        for i in range(nt):
            s = 0.0
            for c in range(nv):
                s += grad[c] * U[c, i]
            A[row, i] = scale * s
        bu[n + row] = min(rhs, BIG)
        bl[n + row] = max(rhs, -BIG) if equality else -BIG
        con_out[j, 0] = value
        con_out[j, 1] = -abs(value - bound) if equality else bound - value
        row += 1
    # Joint limits, in the order of softprio.limits.joint_limit_rows.
    v_lo, v_up = -v_max, v_max.copy()
    if lim_flags[3]:
        if level == 0:
            c_, margin = 0.5, 0.125 * a_max * dt * dt
            d_up = q_max - q - 0.5 * v * dt - margin
            d_lo = q - q_min + 0.5 * v * dt - margin
        else:
            c_ = 1.0
            d_up = q_max - q
            d_lo = q - q_min
        b_up = a_max * (-c_ * dt + np.sqrt((c_ * dt) ** 2 + 2.0 * np.maximum(d_up, 0.0) / a_max))
        b_lo = a_max * (-c_ * dt + np.sqrt((c_ * dt) ** 2 + 2.0 * np.maximum(d_lo, 0.0) / a_max))
        v_up = np.minimum(v_up, b_up)
        v_lo = np.maximum(v_lo, -b_lo)
    use_vel = lim_flags[1] or lim_flags[3]
    if level == 0:
        if lim_flags[2]:
            row = _block(A, bl, bu, row, n, U, 1.0, -a_max, a_max)
        if use_vel:
            row = _block(A, bl, bu, row, n, U, dt, v_lo - v, v_up - v)
        if lim_flags[0]:
            base = q + v * dt
            row = _block(A, bl, bu, row, n, U, 0.5 * dt * dt, q_min - base, q_max - base)
    else:
        if use_vel:
            row = _block(A, bl, bu, row, n, U, 1.0, v_lo, v_up)
        if lim_flags[0]:
            row = _block(A, bl, bu, row, n, U, dt, q_min - q, q_max - q)
        if lim_flags[2]:
            row = _block(A, bl, bu, row, n, U, 1.0, v - a_max * dt, v + a_max * dt)
    for i in range(nt):
        for c in range(nt):
            H[i, c] = 0.0
        qd = 0.5 * abs(cost[i]) + 1e-10 if q_rule == 0 else q_fixed
        H[i, i] = 2.0 * (qd + smoothing)
        f[i] = cost[i] - 2.0 * smoothing * alpha_prev[i]
    return OK


@njit(cache=True)
def finish(x, U, alpha, command):
    """alpha = clip(x, 0, 1) (the solver's tolerance aside) and command = U alpha."""
    nv, nt = U.shape
    for i in range(nt):
        alpha[i] = min(max(x[i], 0.0), 1.0)
    for c in range(nv):
        s = 0.0
        for i in range(nt):
            s += U[c, i] * alpha[i]
        command[c] = s
