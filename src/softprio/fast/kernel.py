"""The compiled part of a control tick: everything after the kinematics pass, up to the QP.

Why compiled: in plain NumPy each small array operation costs ≈ 1 µs on this class of
machine and a tick needs ~100 of them (≈ 450 µs measured); one Numba call does the same
arithmetic in a few µs. The math is exactly that of the reference classes
(:mod:`softprio.tasks`, :mod:`softprio.objectives`, :mod:`softprio.limits`,
:class:`softprio.tuners.QPTuner`), which stay the readable definition; the tests check
that both give the same α and command to 1e-9.

Encodings (built by :mod:`softprio.fast.encode`):
- task_i[i] = (type, frame slot, object index, axis);
  task_f[i] = (k_p, k_d, λ, distance, d_x, d_y, d_z, R*₀₀ … R*₂₂ row-major, λ_max, ε) — TASK_F columns
- fun_i[j] = (type, frame slot, object index, axis);
  fun_f[j] = (weight or gain, form (0 norm, 1 half-squared), bound, equality flag, n_x, n_y, n_z, inflation);
  for objectives the bound and equality slots hold the lowest value g* and a goal flag (1: g* exists),
  and the inflation slot the Huber tolerance τ (Objective.tolerance; 0 = unshaped)
- slide_idx: the tasks with a sliding column, then DESCENT (−1) for the objectives' descent column
"""

from __future__ import annotations

import numpy as np
from numba import njit

from softprio.inplace import read_placements
from softprio.safety import DESCENT, MAX_ACTIVE, PROJECTION_DAMPING, PROJECTION_TOLERANCE
from softprio.tuners.qp import RELATIVE_FLOOR

TASK_POSITION, TASK_AXIS, TASK_POSTURE, TASK_REPULSION, TASK_DAMPING, TASK_GAZE, TASK_ORIENTATION = 0, 1, 2, 3, 4, 5, 6
#: SE(3): the position rows over the orientation rows (FramePoseTask), one 6-row least squares.
TASK_POSE = 7
#: Columns of task_f.
TASK_F = 18
FUN_DISTANCE, FUN_ALIGNMENT, FUN_CLEARANCE, FUN_SEGMENT, FUN_GAZE = 0, 1, 2, 3, 4
#: A function evaluated outside the kernel (e.g. coal distances): its row of ``ext`` holds
#: (value, ∂g/∂t, active flag (constraints; 0 = the row gets no upper bound) or reported error
#: (objectives), ∂g/∂q (nv)).
FUN_EXTERNAL = 5
EXT_HEAD = 3
BIG = 1e30


@njit(cache=True)
def _cholesky_solve(g, rhs, m, y):
    """y[:m] = G⁻¹ rhs[:m] for the symmetric positive definite leading m×m block G of g, given by
    its lower triangle: Cholesky G = L Lᵀ (L written over g's lower triangle), then two
    triangular solves."""
    for a in range(m):
        for b in range(a + 1):
            s = g[a, b]
            for c in range(b):
                s -= g[a, c] * g[b, c]
            if a == b:
                g[a, a] = np.sqrt(s)
            else:
                g[a, b] = s / g[b, b]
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


@njit(cache=True, fastmath=False)
def _dls_column(jac, m, rhs, damping, damping_max, threshold, out):
    """out = −Jᵀ (J Jᵀ + λ² I)⁻¹ rhs for an m×nv J (m ≤ 6), by Cholesky; λ as
    :func:`softprio.linalg.damped_least_squares` (variable near singularities when damping_max > 0)."""
    nv = jac.shape[1]
    g = np.zeros((6, 6))
    for a in range(m):
        for b in range(a + 1):
            s = 0.0
            for c in range(nv):
                s += jac[a, c] * jac[b, c]
            g[a, b] = s
    lam2 = damping * damping
    if damping_max > 0.0:
        full = np.empty((m, m))
        for a in range(m):
            for b in range(a + 1):
                full[a, b] = g[a, b]
                full[b, a] = g[a, b]
        sigma2 = max(np.linalg.eigvalsh(full)[0], 0.0)
        if sigma2 < threshold * threshold:
            lam2 += damping_max * damping_max * (1.0 - sigma2 / (threshold * threshold))
    for a in range(m):
        g[a, a] += lam2
    y = np.zeros(6)
    _cholesky_solve(g, rhs, m, y)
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


@njit(cache=True)
def _orientation_rows(level, kd, kp, R, target, jac, drift, v, jm, rhs):
    """J (into jm) and the law's right-hand side of :class:`OrientationTask`: e = log₃(R R*ᵀ),
    J = Jlog₃ R_eᵀ J_ω, drift Jlog₃ R_eᵀ (J̇_ω q̇)."""
    nv = v.size
    Rd = target.reshape((3, 3))
    Re = R @ Rd.T
    e = np.zeros(3)
    theta = log3(Re, e)
    jl = np.zeros((3, 3))
    jlog3(theta, e, jl)
    je = jl @ Re.T
    for a in range(3):
        for c in range(nv):
            jm[a, c] = je[a, 0] * jac[3, c] + je[a, 1] * jac[4, c] + je[a, 2] * jac[5, c]
    d = je @ drift[3:]
    for a in range(3):
        if level == 0:
            jv = 0.0
            for c in range(nv):
                jv += jm[a, c] * v[c]
            rhs[a] = d[a] + kd * jv + kp * e[a]
        else:
            rhs[a] = kp * e[a]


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
    """The task columns U[:, :n_tasks] (the sliding columns after them are not touched)."""
    nv, nt = U.shape[0], task_i.shape[0]
    jm = np.zeros((6, nv))
    rhs = np.zeros(6)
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
        if kind == TASK_POSITION or kind == TASK_POSE:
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
            if kind == TASK_POSE:  # the orientation rows below the position rows
                m = 6
                _orientation_rows(level, kd, kp, rot[k], task_f[i, 7:16], jac[k], drift[k], v, jm[3:], rhs[3:])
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
        elif kind == TASK_ORIENTATION:
            _orientation_rows(level, kd, kp, rot[k], task_f[i, 7:16], jac[k], drift[k], v, jm, rhs)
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
        _dls_column(jm[:m], m, rhs, lam, task_f[i, 16], task_f[i, 17], col)
        for c in range(nv):
            U[c, i] = col[c]


@njit(cache=True)
def _evaluate(kind, k, obj, axis, form, nd, pos, rot, jac, tgt, obs, grad, ext):
    """Value, ∂g/∂t and reported error of a global function; ∂g/∂q written into grad.
    For FUN_SEGMENT, ``axis`` is the second frame's slot and nd[0] the capsule radius; for
    FUN_EXTERNAL, ``obj`` is the function's row of ``ext``."""
    nv = grad.size
    if kind == FUN_EXTERNAL:
        for c in range(nv):
            grad[c] = ext[obj, EXT_HEAD + c]
        return ext[obj, 0], ext[obj, 1], ext[obj, 2]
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
def _block(A, G, bl, bu, row, n, U, scale, lo, up):
    """A limit block scale·U (and its joint-space rows scale·I) with bounds lo, up."""
    nv, nt = U.shape
    for j in range(nv):
        for i in range(nt):
            A[row + j, i] = U[j, i] * scale
        for c in range(nv):
            G[row + j, c] = scale if c == j else 0.0
        bl[n + row + j] = max(lo[j], -BIG)
        bu[n + row + j] = min(up[j], BIG)
    return row + nv


@njit(cache=True)
def _solve_passive(Q, b, passive, z):
    """z = the solution of Q_PP z_P = b_P on the passive set P (z = 0 elsewhere), by Cholesky:
    Q = G Gᵀ + εI is positive definite, so every principal submatrix is."""
    k = Q.shape[0]
    idx = np.empty(k, dtype=np.int64)
    m = 0
    for j in range(k):
        z[j] = 0.0
        if passive[j]:
            idx[m] = j
            m += 1
    G = np.empty((m, m))
    rhs = np.empty(m)
    for a in range(m):
        rhs[a] = b[idx[a]]
        for c in range(a + 1):
            G[a, c] = Q[idx[a], idx[c]]
    y = np.empty(m)
    _cholesky_solve(G, rhs, m, y)
    for a in range(m):
        z[idx[a]] = y[a]


@njit(cache=True)
def _cone_projection(Gc, x, out):
    """out = the point of {d : G_c d ≤ 0} closest to x, as :func:`softprio.safety.cone_projection`
    defines it: d = x − G_cᵀλ* with λ* the unique minimiser of ½‖x − G_cᵀλ‖² + ½ε‖λ‖² over λ ≥ 0
    (ε = PROJECTION_DAMPING). The reference enumerates the 2^k active subsets for the KKT point
    (≈ 0.5 ms at k = 8 here); this finds the same point by Lawson and Hanson's active set
    (a few Cholesky solves of at most k × k), stopping at the same tolerance."""
    k, nv = Gc.shape
    scale = PROJECTION_TOLERANCE * (1.0 + np.sqrt(np.sum(Gc * Gc)) * np.sqrt(np.sum(x * x)))
    Q = np.empty((k, k))
    b = np.empty(k)
    for a in range(k):
        acc = 0.0
        for c in range(nv):
            acc += Gc[a, c] * x[c]
        b[a] = acc
        for e in range(a + 1):
            acc = 0.0
            for c in range(nv):
                acc += Gc[a, c] * Gc[e, c]
            Q[a, e] = acc
            Q[e, a] = acc
        Q[a, a] += PROJECTION_DAMPING
    lam = np.zeros(k)
    z = np.zeros(k)
    w = np.empty(k)
    passive = np.zeros(k, dtype=np.bool_)
    for _ in range(30 * k + 30):  # each outer step adds a row; the bound guards against cycling
        # w = b − Qλ: for rows at λ_j = 0, G_j d; the KKT point has w_j ≤ tolerance there.
        best, j_best = scale, -1
        for a in range(k):
            acc = b[a]
            for e in range(k):
                acc -= Q[a, e] * lam[e]
            w[a] = acc
            if not passive[a] and acc > best:
                best, j_best = acc, a
        if j_best < 0:
            break
        passive[j_best] = True
        for _inner in range(k + 1):
            _solve_passive(Q, b, passive, z)
            step, leaving = 1.0, -1
            for a in range(k):
                if passive[a] and z[a] <= 0.0:
                    ratio = lam[a] / (lam[a] - z[a]) if lam[a] - z[a] > 0.0 else 0.0
                    if leaving < 0 or ratio < step:
                        step, leaving = ratio, a
            if leaving < 0:
                for a in range(k):
                    lam[a] = z[a]
                break
            for a in range(k):
                lam[a] += step * (z[a] - lam[a])
            # The row that limited the step leaves (exactly: rounding must not keep it at +1e-17).
            passive[leaving] = False
            lam[leaving] = 0.0
            for a in range(k):
                if passive[a] and lam[a] <= 0.0:
                    passive[a] = False
                    lam[a] = 0.0
    for c in range(nv):
        acc = x[c]
        for a in range(k):
            acc -= Gc[a, c] * lam[a]
        out[c] = acc


@njit(cache=True)
def _sliding(U, n_tasks, slide_idx, total, dt, cgrad, con_out_value, con_f, activation, kappa, circ, bonus,
             goal, goal_error, goal_rate, gains):  # fmt: skip
    """The sliding columns U[:, n_tasks:] and their cost incentives, as
    :func:`softprio.safety.sliding_columns` (the descent column from the goal objectives'
    gradient, error and rate and the gains (k_p, k_d, λ) of the first sliding task)."""
    nv, ns, nc = U.shape[0], slide_idx.size, cgrad.shape[0]
    for s in range(ns):
        bonus[s] = 0.0
        for c in range(nv):
            U[c, n_tasks + s] = 0.0
    act = np.zeros(nc, dtype=np.int64)
    margins = np.zeros(nc)
    k = 0
    for j in range(nc):
        if con_f[j, 3] != 0.0:
            continue
        margin = (con_f[j, 2] - con_f[j, 7]) - con_out_value[j]
        if margin < activation:
            act[k] = j
            margins[k] = margin
            k += 1
    if ns == 0 or k == 0:
        return
    order = np.argsort(margins[:k], kind="mergesort")[:MAX_ACTIVE]
    phi = min(max(1.0 - margins[order[0]] / activation, 0.0), 1.0)
    if phi == 0.0:
        return
    chosen = np.sort(act[:k][order])
    Gc = np.empty((chosen.size, nv))
    for a in range(chosen.size):
        Gc[a] = cgrad[chosen[a]]
    circ_p = np.zeros(nv)
    _cone_projection(Gc, np.ascontiguousarray(circ), circ_p)
    circ_norm = np.sqrt(np.sum(circ_p * circ_p))
    u = np.zeros(nv)
    t = np.zeros(nv)
    for s in range(ns):
        if slide_idx[s] == DESCENT:
            for c in range(nv):
                u[c] = -goal[c]
            _cone_projection(Gc, u, t)
            scale = phi * (gains[0] * goal_error + gains[1] * goal_rate) / (np.sum(t * t) + gains[2] * gains[2])
            for c in range(nv):
                U[c, n_tasks + s] = scale * t[c]
            continue
        own = 0.0
        for c in range(nv):
            u[c] = U[c, slide_idx[s]]
            own += total[c] * u[c]
        own *= dt
        _cone_projection(Gc, u, t)
        u_norm = np.sqrt(np.sum(u * u))
        t_norm = np.sqrt(np.sum(t * t))
        if kappa > 0.0 and u_norm > 0.0 and circ_norm > 0.0 and t_norm < kappa * u_norm:
            gamma = 1.0 - t_norm / (kappa * u_norm)
            for c in range(nv):
                t[c] += gamma * (u_norm / circ_norm) * circ_p[c]
            bonus[s] = -phi * gamma * kappa * abs(own)
        for c in range(nv):
            U[c, n_tasks + s] = phi * t[c]


#: Return codes of :func:`tick_kernel`.
OK, BAD_STATE, BAD_SCENE = 0, 1, 2


@njit(cache=True)
def tick_kernel(
    level, dt, q, v, jw, djw, frame_h, support, pos, rot, jac, vel, drift, tgt, obs, ext, rec,
    task_i, task_f, post_ref, post_mask, obj_i, obj_f, con_i, con_f,
    lim_flags, q_min, q_max, v_max, a_max, q_rule, q_fixed, smoothing, relative, alpha_prev,
    slide_idx, activation, kappa, circ,
    U, cost, A, G, cgrad, bl, bu, H, f, obj_out, con_out,
):  # fmt: skip
    """Fill U (task columns, then sliding columns), the QP (H, f, A, bl, bu in DAQP's layout:
    n simple bounds first), the rows in joint space G (A = G U) and the per-function outputs
    obj_out[j] = (value, error), con_out[j] = (value, margin). ``rec`` = (w, q_g) of the stall
    recovery (softprio.recovery): w > 0 adds w ‖q − q_g‖ to the objectives.
    Returns OK, or BAD_STATE / BAD_SCENE (then nothing is written) for non-finite input."""
    nv, nt = U.shape
    n_tasks = task_i.shape[0]
    if not all_finite(q, v, q, v):
        return BAD_STATE
    if not all_finite(tgt, obs, tgt, obs):
        return BAD_SCENE
    frame_kinematics(v, jw, djw, frame_h, support, pos, rot, jac, vel, drift)
    _task_columns(level, q, v, pos, rot, jac, vel, drift, tgt, obs, task_i, task_f, post_ref, post_mask, U)
    grad = np.zeros(nv)
    total = np.zeros(nv)
    goal = np.zeros(nv)
    goal_error, goal_rate = 0.0, 0.0
    for j in range(obj_i.shape[0]):
        value, rate, err = _evaluate(obj_i[j, 0], obj_i[j, 1], obj_i[j, 2], obj_i[j, 3], obj_f[j, 1], obj_f[j, 4:7],
                                     pos, rot, jac, tgt, obs, grad, ext)  # fmt: skip
        obj_out[j, 0] = value
        obj_out[j, 1] = err
        w = obj_f[j, 0]
        excess = value - obj_f[j, 2]
        tau = obj_f[j, 7]
        slope = 1.0
        if obj_f[j, 3] != 0.0 and tau > 0.0:  # Huber shaping (Objective.shaped)
            if excess < tau:
                slope = max(excess, 0.0) / tau
                excess = 0.5 * excess * excess / tau
            else:
                excess -= 0.5 * tau
        ws = w * slope
        for c in range(nv):
            total[c] += ws * grad[c]
        if obj_f[j, 3] != 0.0:
            goal_error += w * excess
            goal_rate += ws * rate
            for c in range(nv):
                goal[c] += ws * grad[c]
    if rec[0] > 0.0:
        norm = 0.0
        for c in range(nv):
            norm += (q[c] - rec[1 + c]) ** 2
        norm = np.sqrt(norm)
        inv = rec[0] / norm if norm > 1e-12 else 0.0
        for c in range(nv):
            total[c] += inv * (q[c] - rec[1 + c])
            goal[c] += inv * (q[c] - rec[1 + c])
        goal_error += rec[0] * norm
    for c in range(nv):
        goal_rate += goal[c] * v[c]
    n = nt
    for i in range(n):
        bl[i] = 0.0
        bu[i] = 1.0
    scale = dt if level == 0 else 1.0
    nc = con_i.shape[0]
    for j in range(nc):
        value, rate, _ = _evaluate(con_i[j, 0], con_i[j, 1], con_i[j, 2], con_i[j, 3], con_f[j, 1], con_f[j, 4:7],
                                   pos, rot, jac, tgt, obs, grad, ext)  # fmt: skip
        gain, bound, equality = con_f[j, 0], con_f[j, 2], con_f[j, 3] != 0.0
        rhs = -gain * (value - (bound - con_f[j, 7])) - rate
        if level == 0:
            for c in range(nv):
                rhs -= grad[c] * v[c]
        for c in range(nv):
            cgrad[j, c] = grad[c]
            G[j, c] = scale * grad[c]
        bu[n + j] = min(rhs, BIG)
        if con_i[j, 0] == FUN_EXTERNAL and ext[con_i[j, 2], 2] == 0.0:
            bu[n + j] = BIG
        bl[n + j] = max(rhs, -BIG) if equality else -BIG
        con_out[j, 0] = value
        con_out[j, 1] = -abs(value - bound) if equality else bound - value
    bonus = np.zeros(nt - n_tasks)
    if nt > n_tasks:
        lead = slide_idx[0] if slide_idx.size > 0 and slide_idx[0] >= 0 else 0
        _sliding(U, n_tasks, slide_idx, total, dt, cgrad, con_out[:, 0], con_f, activation, kappa, circ, bonus,
                 goal, goal_error, goal_rate, task_f[lead, 0:3])  # fmt: skip
    for i in range(nt):
        s = 0.0
        for c in range(nv):
            s += total[c] * U[c, i]
        cost[i] = dt * s
    for i in range(n_tasks, nt):
        cost[i] += bonus[i - n_tasks]
    for j in range(nc):
        for i in range(nt):
            s = 0.0
            for c in range(nv):
                s += cgrad[j, c] * U[c, i]
            A[j, i] = scale * s
    row = nc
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
            row = _block(A, G, bl, bu, row, n, U, 1.0, -a_max, a_max)
        if use_vel:
            row = _block(A, G, bl, bu, row, n, U, dt, v_lo - v, v_up - v)
        if lim_flags[0]:
            base = q + v * dt
            row = _block(A, G, bl, bu, row, n, U, 0.5 * dt * dt, q_min - base, q_max - base)
    else:
        if use_vel:
            row = _block(A, G, bl, bu, row, n, U, 1.0, v_lo, v_up)
        if lim_flags[0]:
            row = _block(A, G, bl, bu, row, n, U, dt, q_min - q, q_max - q)
        if lim_flags[2]:
            row = _block(A, G, bl, bu, row, n, U, 1.0, v - a_max * dt, v + a_max * dt)
    for i in range(nt):
        for c in range(nt):
            H[i, c] = 0.0
        qd = 0.5 * abs(cost[i]) + 1e-10 if q_rule == 0 else q_fixed
        r = smoothing * (0.5 * abs(cost[i]) + RELATIVE_FLOOR) if relative != 0.0 else smoothing
        H[i, i] = 2.0 * (qd + r)
        f[i] = cost[i] - 2.0 * r * alpha_prev[i]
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


# ----------------------------------------------------------------------------- packed entry
# Why packed: a call from Python into Numba costs ≈ 0.13 µs per array argument to unbox;
# tick_kernel takes 41, so the tick enters through tick_packed, whose constants and buffers
# are views into three flat arrays (ci: ints, cf: floats, work: outputs and scratch).
# The block order below is shared with CompiledController, which allocates the arrays.


def const_int_offsets(n_tasks, no, nc, nf, ns):
    """Offsets in ci, after the header, of: task_i, obj_i, con_i, lim_flags, the frames'
    placement addresses (nf × 2: rotation, translation), the sliding tasks' indices, end
    (the first is 0)."""
    sizes = np.array([0, 4 * n_tasks, 4 * no, 4 * nc, 4, 2 * nf, ns])
    out = np.zeros(sizes.size + 1, dtype=np.int64)
    out[1:] = np.cumsum(sizes)
    return out


#: Scalars at the start of cf: dt, q_fixed, smoothing, slide activation, circulation κ,
#: relative smoothing (1.0) or absolute (0.0).
N_SCALARS = 6


def const_float_offsets(n_tasks, nv, no, nc, nf):
    """Offsets in cf of: scalars, task_f, post_ref, post_mask, obj_f, con_f, support, limits
    (q_min, q_max, v_max, a_max), the circulation direction, end."""
    sizes = np.array([N_SCALARS, TASK_F * n_tasks, n_tasks * nv, n_tasks * nv, 8 * no, 8 * nc, nf * nv, 4 * nv, nv])
    out = np.zeros(sizes.size + 1, dtype=np.int64)
    out[1:] = np.cumsum(sizes)
    return out


def work_offsets(nt, nv, no, nc, nf, m):
    """Offsets in work (nt = all weights: tasks and sliding columns) of: U, cost, A, bl, bu,
    H, f, obj_out, con_out, frame_h, pos, rot, jac, vel, drift, G, cgrad, end."""
    sizes = np.array([nv * nt, nt, m * nt, nt + m, nt + m, nt * nt, nt, 2 * no, 2 * nc,
                      16 * nf, 3 * nf, 9 * nf, 6 * nv * nf, 6 * nf, 6 * nf, m * nv, nc * nv])  # fmt: skip
    out = np.zeros(sizes.size + 1, dtype=np.int64)
    out[1:] = np.cumsum(sizes)
    return out


#: ci starts with HEADER ints: level, q_rule, nt (all weights), nv, no, nc, nf, m, ns (sliding
#: columns), then the 8 int, 10 float and 18 work offsets (so that the tick computes none of them).
HEADER = 9 + 8 + 10 + 18


def int_header(level, q_rule, nt, nv, no, nc, nf, m, ns):
    """The first HEADER entries of ci."""
    return np.concatenate([
        [level, q_rule, nt, nv, no, nc, nf, m, ns],
        HEADER + const_int_offsets(nt - ns, no, nc, nf, ns), const_float_offsets(nt - ns, nv, no, nc, nf),
        work_offsets(nt, nv, no, nc, nf, m),
    ]).astype(np.int64)  # fmt: skip


@njit(cache=True)
def tick_packed(q, v, jw, djw, tgt, obs, ext, rec, alpha_prev, ci, cf, work):
    """:func:`tick_kernel` on the packed arrays (see the block offsets above)."""
    level, q_rule, nt, nv, no, nc, nf, m, ns = ci[0], ci[1], ci[2], ci[3], ci[4], ci[5], ci[6], ci[7], ci[8]
    n_tasks = nt - ns
    oi, of, ow = ci[9:17], ci[17:27], ci[27:45]
    task_i = ci[oi[1] : oi[2]].reshape((n_tasks, 4))
    obj_i = ci[oi[2] : oi[3]].reshape((no, 4))
    con_i = ci[oi[3] : oi[4]].reshape((nc, 4))
    lim_flags = ci[oi[4] : oi[5]]
    placements = ci[oi[5] : oi[6]].reshape((nf, 2))
    slide_idx = ci[oi[6] : oi[7]]
    dt, q_fixed, smoothing, activation, kappa, relative = cf[0], cf[1], cf[2], cf[3], cf[4], cf[5]
    task_f = cf[of[1] : of[2]].reshape((n_tasks, TASK_F))
    post_ref = cf[of[2] : of[3]].reshape((n_tasks, nv))
    post_mask = cf[of[3] : of[4]].reshape((n_tasks, nv))
    obj_f = cf[of[4] : of[5]].reshape((no, 8))
    con_f = cf[of[5] : of[6]].reshape((nc, 8))
    support = cf[of[6] : of[7]].reshape((nf, nv))
    lim = cf[of[7] : of[8]].reshape((4, nv))
    circ = cf[of[8] : of[9]]
    U = work[ow[0] : ow[1]].reshape((nv, nt))
    cost = work[ow[1] : ow[2]]
    A = work[ow[2] : ow[3]].reshape((m, nt))
    bl, bu = work[ow[3] : ow[4]], work[ow[4] : ow[5]]
    H = work[ow[5] : ow[6]].reshape((nt, nt))
    f = work[ow[6] : ow[7]]
    obj_out = work[ow[7] : ow[8]].reshape((no, 2))
    con_out = work[ow[8] : ow[9]].reshape((nc, 2))
    frame_h = work[ow[9] : ow[10]].reshape((nf, 4, 4))
    pos = work[ow[10] : ow[11]].reshape((nf, 3))
    rot = work[ow[11] : ow[12]].reshape((nf, 3, 3))
    jac = work[ow[12] : ow[13]].reshape((nf, 6, nv))
    vel = work[ow[13] : ow[14]].reshape((nf, 6))
    drift = work[ow[14] : ow[15]].reshape((nf, 6))
    G = work[ow[15] : ow[16]].reshape((m, nv))
    cgrad = work[ow[16] : ow[17]].reshape((nc, nv))
    read_placements(placements, frame_h)
    return tick_kernel(
        level, dt, q, v, jw, djw, frame_h, support, pos, rot, jac, vel, drift, tgt, obs, ext, rec,
        task_i, task_f, post_ref, post_mask, obj_i, obj_f, con_i, con_f,
        lim_flags, lim[0], lim[1], lim[2], lim[3], q_rule, q_fixed, smoothing, relative, alpha_prev,
        slide_idx, activation, kappa, circ,
        U, cost, A, G, cgrad, bl, bu, H, f, obj_out, con_out,
    )  # fmt: skip
