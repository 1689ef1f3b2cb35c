"""The compiled part of a control tick: everything after Pinocchio's kinematics pass, up to the QP.

Why compiled: in plain NumPy each small array operation costs ≈ 1 µs on this class of
machine and a tick needs ~100 of them (≈ 450 µs measured); one Numba call does the same
arithmetic in a few µs. This module holds the pipeline only: the tracked frames' kinematics,
a static dispatch to each task's ``rows`` and each function's ``value`` (which live in their
own modules beside their readable NumPy classes, :mod:`softprio.encoding`), the objectives'
cost, the constraint rows, the sliding columns (:mod:`softprio.fast.sliding`), the joint-limit
rows (as :func:`softprio.limits.joint_limit_rows`) and the QP's H and f (as
:class:`softprio.tuners.QPTuner`). The tests check that it gives the reference path's α and
command to 1e-9.

Everything enters through :func:`tick_packed`, whose constants and buffers are blocks of three
flat arrays (ci: ints, cf: floats, work: outputs and scratch), laid out by
:mod:`softprio.fast.layout`: a call from Python into Numba costs ≈ 0.13 µs per array argument.
"""

from __future__ import annotations

from collections import namedtuple

import numpy as np
from numba import njit

from softprio.encoding import INTS, TASK_HEAD, USER
from softprio.fast import layout as lo
from softprio.fast.dense import dls_column
from softprio.fast.extension import call_hierarchy, call_rows, call_value
from softprio.fast.inputs import all_finite, frame_kinematics
from softprio.fast.sliding import sliding_columns
from softprio.inplace import read_placements
from softprio.objectives import axis_alignment as fun_alignment
from softprio.objectives import clearance as fun_clearance
from softprio.objectives import gaze_alignment as fun_gaze
from softprio.objectives import pose_distance as fun_pose
from softprio.objectives import segment_clearance as fun_segment
from softprio.objectives import target_distance as fun_distance
from softprio.tasks import axis_alignment, damping, frame_position, gaze, orientation, pose, posture, repulsion
from softprio.tuners.qp import RELATIVE_FLOOR

#: A function evaluated outside the kernel (e.g. coal distances): its row of ``ext`` holds
#: (value, ∂g/∂t, active flag (constraints; 0 = the row gets no upper bound) or reported error
#: (objectives), ∂g/∂q (nv)).
EXTERNAL = -2
EXT_HEAD = 3
BIG = 1e30
#: Return codes of :func:`tick_packed`.
OK, BAD_STATE, BAD_SCENE = 0, 1, 2

#: The tracked frames' kinematics of this tick, and the measured scene.
Frames = namedtuple("Frames", "pos rot jac vel drift")
Measured = namedtuple("Measured", "q v tgt obs ext")


@njit(cache=True)
def _view(flat, offsets, k):
    """Block k of a flat array."""
    return flat[offsets[k] : offsets[k + 1]]


@njit(cache=True)
def _dims(q, fr, ms, ints, par):
    """The shapes an extension's adapter rebuilds its arrays with (:mod:`softprio.fast.extension`)."""
    return np.array([q.size, fr.pos.shape[0], ms.tgt.shape[0], ms.obs.shape[0], ints.size, par.size], dtype=np.int64)


@njit(cache=True)
def task_rows(level, ms, fr, ints, par, jm, rhs, col):
    """The static dispatch to a task's compiled rows (signature: :mod:`softprio.encoding`)."""
    kind = ints[0]
    args = (level, ms.q, ms.v, fr.pos, fr.rot, fr.jac, fr.vel, fr.drift, ms.tgt, ms.obs, ints, par, jm, rhs, col)
    if kind == frame_position.KIND:
        return frame_position.rows(*args)
    if kind == axis_alignment.KIND:
        return axis_alignment.rows(*args)
    if kind == posture.KIND:
        return posture.rows(*args)
    if kind == repulsion.KIND:
        return repulsion.rows(*args)
    if kind == damping.KIND:
        return damping.rows(*args)
    if kind == gaze.KIND:
        return gaze.rows(*args)
    if kind == orientation.KIND:
        return orientation.rows(*args)
    if kind == pose.KIND:
        return pose.rows(*args)
    return call_rows(ints[4], *args, _dims(ms.q, fr, ms, ints, par))


@njit(cache=True)
def function_value(ms, fr, ints, par, grad):
    """The static dispatch to a global function's compiled value: (g, ∂g/∂t, reported error),
    ∂g/∂q into grad."""
    kind = ints[0]
    args = (ms.q, ms.v, fr.pos, fr.rot, fr.jac, fr.vel, ms.tgt, ms.obs, ints, par, grad)
    if kind == EXTERNAL:  # ints[2]: the function's row of ext
        row = ms.ext[ints[2]]
        for c in range(grad.size):
            grad[c] = row[EXT_HEAD + c]
        return row[0], row[1], row[2]
    if kind == fun_distance.KIND:
        return fun_distance.value(*args)
    if kind == fun_alignment.KIND:
        return fun_alignment.value(*args)
    if kind == fun_clearance.KIND:
        return fun_clearance.value(*args)
    if kind == fun_segment.KIND:
        return fun_segment.value(*args)
    if kind == fun_gaze.KIND:
        return fun_gaze.value(*args)
    if kind == fun_pose.KIND:
        return fun_pose.value(*args)
    out = np.empty(3)
    call_value(ints[4], *args, out, _dims(ms.q, fr, ms, ints, par))
    return out[0], out[1], out[2]


@njit(cache=True)
def _hierarchy_jacobian(kind, m_rows, jm, par, nv, out):
    """A task's Jacobian for the hierarchy columns into out; its rows, or −1 when it takes no part
    this tick (Task.hierarchy_jacobian): the rows it filled, a posture task's selection of I."""
    if m_rows > 0:
        for a in range(m_rows):
            for c in range(nv):
                out[a, c] = jm[a, c]
        return m_rows
    if kind == posture.KIND:  # par = (head, q* (nv), mask (nv))
        rows = 0
        for c in range(nv):
            if par[TASK_HEAD + nv + c] != 0.0:
                for b in range(nv):
                    out[rows, b] = 1.0 if b == c else 0.0
                rows += 1
        return rows
    return -1


@njit(cache=True)
def _block(A, G, bl, bu, row, n, U, scale, lo, up, part):
    """A limit block scale·U (part 2 or 3) and its joint-space rows scale·I with bounds lo, up
    (part 1 or 3)."""
    nv, nt = U.shape
    for j in range(nv):
        if part != 1:
            for i in range(nt):
                A[row + j, i] = U[j, i] * scale
        if part != 2:
            for c in range(nv):
                G[row + j, c] = scale if c == j else 0.0
            bl[n + row + j] = max(lo[j], -BIG)
            bu[n + row + j] = min(up[j], BIG)
    return row + nv


@njit(cache=True)
def limit_rows(level, dt, q, v, lim_flags, lim, U, A, G, bl, bu, row, part=3):
    """Joint limits, in the order of :func:`softprio.limits.joint_limit_rows` (loops rather than
    array expressions: the same arithmetic, a fraction of the compile time): their rows in joint
    space G and bounds (part 1), their rows for the columns A = G U (part 2), or both (3)."""
    n, nv = U.shape[1], q.size
    q_min, q_max, v_max, a_max = lim[0], lim[1], lim[2], lim[3]
    v_lo, v_up, lo, up = np.empty(nv), np.empty(nv), np.empty(nv), np.empty(nv)
    for j in range(nv):
        v_lo[j], v_up[j] = -v_max[j], v_max[j]
        if lim_flags[3]:  # viability: the velocity that can still stop before the limit
            if level == 0:
                c_, margin = 0.5, 0.125 * a_max[j] * dt * dt
                d_up = q_max[j] - q[j] - 0.5 * v[j] * dt - margin
                d_lo = q[j] - q_min[j] + 0.5 * v[j] * dt - margin
            else:
                c_ = 1.0
                d_up = q_max[j] - q[j]
                d_lo = q[j] - q_min[j]
            b_up = a_max[j] * (-c_ * dt + np.sqrt((c_ * dt) ** 2 + 2.0 * max(d_up, 0.0) / a_max[j]))
            b_lo = a_max[j] * (-c_ * dt + np.sqrt((c_ * dt) ** 2 + 2.0 * max(d_lo, 0.0) / a_max[j]))
            v_up[j] = min(v_up[j], b_up)
            v_lo[j] = max(v_lo[j], -b_lo)
    use_vel = lim_flags[1] or lim_flags[3]
    # Each block: (which, scale); which 0 acceleration, 1 velocity, 2 position.
    order = ((0, 1.0), (1, dt), (2, 0.5 * dt * dt)) if level == 0 else ((1, 1.0), (2, dt), (0, 1.0))
    for which, scale in order:
        if (which == 0 and not lim_flags[2]) or (which == 1 and not use_vel) or (which == 2 and not lim_flags[0]):
            continue
        for j in range(nv):
            if which == 0:  # |q̈| ≤ a_max, or at velocity level |q̇ − q̇_prev| ≤ a_max dt
                lo[j], up[j] = (-a_max[j], a_max[j]) if level == 0 else (v[j] - a_max[j] * dt, v[j] + a_max[j] * dt)
            elif which == 1:
                lo[j], up[j] = (v_lo[j] - v[j], v_up[j] - v[j]) if level == 0 else (v_lo[j], v_up[j])
            else:
                base = q[j] + v[j] * dt if level == 0 else q[j]
                lo[j], up[j] = q_min[j] - base, q_max[j] - base
        row = _block(A, G, bl, bu, row, n, U, scale, lo, up, part)


@njit(cache=True)
def tick_packed(q, v, jw, djw, tgt, obs, ext, rec, alpha_prev, ci, cf, work, stage):
    """Fill U (task columns, then sliding columns), the QP (H, f, A, bl, bu in DAQP's layout:
    n simple bounds first), the rows in joint space G (A = G U) and the per-function outputs
    obj_out[j] = (value, error), con_out[j] = (value, margin). ``rec`` = (w, q_g) of the stall
    recovery (softprio.recovery): w > 0 adds w ‖q − q_g‖ to the objectives.

    ``stage`` 0 runs the whole tick; 1 stops once the tasks' own columns, their Jacobians, the
    rows in joint space G and their bounds are written (constrained columns replace the columns
    then, :mod:`softprio.constrained_columns`); 2 runs the rest on the columns in U.
    Returns OK, or BAD_STATE / BAD_SCENE (then nothing is written) for non-finite input."""
    level, q_rule, nt, nv, no, nc, nf, m, ns = ci[0], ci[1], ci[2], ci[3], ci[4], ci[5], ci[6], ci[7], ci[8]
    hierarchy = ci[9]
    n_tasks = nt - ns
    oi, of, ow = ci[lo.HEAD : lo.HEAD_F], ci[lo.HEAD_F : lo.HEAD_W], ci[lo.HEAD_W : lo.HEADER]
    task_i = _view(ci, oi, lo.I_TASK).reshape((n_tasks, INTS))
    tpar_o = _view(ci, oi, lo.I_TPAR_O)
    fun_i = _view(ci, oi, lo.I_FUN).reshape((no + nc, INTS))
    fpar_o = _view(ci, oi, lo.I_FPAR_O)
    lim_flags = _view(ci, oi, lo.I_LIMITS)
    placements = _view(ci, oi, lo.I_PLACEMENTS).reshape((nf, 2))
    slide_idx = _view(ci, oi, lo.I_SLIDE)
    in_hierarchy = _view(ci, oi, lo.I_HIER)
    dt, q_fixed, smoothing, activation, kappa, relative = cf[0], cf[1], cf[2], cf[3], cf[4], cf[5]
    priority_weight, priority_decay, priority_ridge, hierarchy_damping = cf[6], cf[7], cf[8], cf[9]
    tpar = _view(cf, of, lo.F_TPAR)
    fpar = _view(cf, of, lo.F_FPAR)
    obj_f = _view(cf, of, lo.F_OBJ).reshape((no, 4))
    con_f = _view(cf, of, lo.F_CON).reshape((nc, 4))
    support = _view(cf, of, lo.F_SUPPORT).reshape((nf, nv))
    lim = _view(cf, of, lo.F_LIMITS).reshape((4, nv))
    circ = _view(cf, of, lo.F_CIRC)
    U = _view(work, ow, lo.W_U).reshape((nv, nt))
    cost = _view(work, ow, lo.W_COST)
    A = _view(work, ow, lo.W_A).reshape((m, nt))
    bl, bu = _view(work, ow, lo.W_BL), _view(work, ow, lo.W_BU)
    H = _view(work, ow, lo.W_H).reshape((nt, nt))
    f = _view(work, ow, lo.W_F)
    obj_out = _view(work, ow, lo.W_OBJ).reshape((no, 2))
    con_out = _view(work, ow, lo.W_CON).reshape((nc, 2))
    frame_h = _view(work, ow, lo.W_FRAME_H).reshape((nf, 4, 4))
    fr = Frames(
        _view(work, ow, lo.W_POS).reshape((nf, 3)), _view(work, ow, lo.W_ROT).reshape((nf, 3, 3)),
        _view(work, ow, lo.W_JAC).reshape((nf, 6, nv)), _view(work, ow, lo.W_VEL).reshape((nf, 6)),
        _view(work, ow, lo.W_DRIFT).reshape((nf, 6)),
    )  # fmt: skip
    G = _view(work, ow, lo.W_G).reshape((m, nv))
    cgrad = _view(work, ow, lo.W_CGRAD).reshape((nc, nv))
    h_m = _view(work, ow, lo.W_HROWS)
    h_jac = _view(work, ow, lo.W_HJAC).reshape((h_m.size, max(6, nv) if h_m.size else 0, nv))  # layout.hierarchy_rows
    if not all_finite(q, v, q, v):
        return BAD_STATE
    if not all_finite(tgt, obs, tgt, obs):
        return BAD_SCENE
    ms = Measured(q, v, tgt, obs, ext)
    grad = np.zeros(nv)
    scale = dt if level == 0 else 1.0
    if stage != 2:
        read_placements(placements, frame_h)
        frame_kinematics(v, jw, djw, frame_h, support, fr.pos, fr.rot, fr.jac, fr.vel, fr.drift)
        jm, rhs, col = np.zeros((6, nv)), np.zeros(6), np.zeros(nv)
        for i in range(n_tasks):  # each task's rows, then −J⁺ rhs (or its own column)
            par = tpar[tpar_o[i] : tpar_o[i + 1]]
            m_rows = task_rows(level, ms, fr, task_i[i], par, jm, rhs, col)
            if m_rows > 0:
                dls_column(jm[:m_rows], m_rows, rhs, par[2], par[3], par[4], col)
            for c in range(nv):
                U[c, i] = col[c]
            if hierarchy != 0:
                inside = in_hierarchy[i] != 0
                h_m[i] = _hierarchy_jacobian(task_i[i, 0], m_rows, jm, par, nv, h_jac[i]) if inside else -1
        for j in range(nc):  # the constraints' rows in joint space and their bounds
            ints = fun_i[no + j]
            value, rate, _ = function_value(ms, fr, ints, fpar[fpar_o[no + j] : fpar_o[no + j + 1]], grad)
            gain, bound, equality, inflation = con_f[j, 0], con_f[j, 1], con_f[j, 2] != 0.0, con_f[j, 3]
            rhs_j = -gain * (value - (bound - inflation)) - rate
            if level == 0:
                for c in range(nv):
                    rhs_j -= grad[c] * v[c]
            for c in range(nv):
                cgrad[j, c] = grad[c]
                G[j, c] = scale * grad[c]
            bu[nt + j] = min(rhs_j, BIG)
            if ints[0] == EXTERNAL and ext[ints[2], 2] == 0.0:
                bu[nt + j] = BIG
            bl[nt + j] = max(rhs_j, -BIG) if equality else -BIG
            con_out[j, 0] = value
            con_out[j, 1] = -abs(value - bound) if equality else bound - value
        limit_rows(level, dt, q, v, lim_flags, lim, U, A, G, bl, bu, nc, 1)
        if stage == 1:
            return OK
        if hierarchy > 0:
            call_hierarchy(hierarchy, U, h_jac, h_m, hierarchy_damping, np.array([nv, nt, n_tasks, h_jac.shape[1]]))
    total = np.zeros(nv)
    goal = np.zeros(nv)
    goal_error, goal_rate = 0.0, 0.0
    for j in range(no):
        value, rate, err = function_value(ms, fr, fun_i[j], fpar[fpar_o[j] : fpar_o[j + 1]], grad)
        obj_out[j, 0] = value
        obj_out[j, 1] = err
        w, lowest, is_goal, tau = obj_f[j, 0], obj_f[j, 1], obj_f[j, 2] != 0.0, obj_f[j, 3]
        excess = value - lowest
        slope = 1.0
        if is_goal and tau > 0.0:  # Huber shaping (Objective.shaped)
            if excess < tau:
                slope = max(excess, 0.0) / tau
                excess = 0.5 * excess * excess / tau
            else:
                excess -= 0.5 * tau
        ws = w * slope
        for c in range(nv):
            total[c] += ws * grad[c]
        if is_goal:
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
    for i in range(nt):
        bl[i] = 0.0
        bu[i] = 1.0
    bonus = np.zeros(ns)
    if ns > 0:
        lead = slide_idx[0] if slide_idx[0] >= 0 else 0
        gains = tpar[tpar_o[lead] : tpar_o[lead] + 3]
        sliding_columns(U, n_tasks, slide_idx, total, dt, cgrad, con_out[:, 0], con_f, activation, kappa, circ, bonus,
                        goal, goal_error, goal_rate, gains)  # fmt: skip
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
    limit_rows(level, dt, q, v, lim_flags, lim, U, A, G, bl, bu, nc, 2)
    for i in range(nt):
        for c in range(nt):
            H[i, c] = 0.0
        qd = 0.5 * abs(cost[i]) + 1e-10 if q_rule == 0 else (priority_ridge if q_rule == 2 else q_fixed)
        r = smoothing * (0.5 * abs(cost[i]) + RELATIVE_FLOOR) if relative != 0.0 else smoothing
        H[i, i] = 2.0 * (qd + r)
        f[i] = cost[i] - 2.0 * r * alpha_prev[i]
        # The priority rule's pull towards 1 (QPTuner.priority_pull); none on a task outside the
        # hierarchy under constrained columns (SoftPriorityController.column_ranks).
        if q_rule == 2 and i < n_tasks and (hierarchy >= 0 or in_hierarchy[i] != 0):
            rho = priority_weight * priority_decay ** float(i)
            H[i, i] += 2.0 * rho
            f[i] -= 2.0 * rho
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


__all__ = ["BAD_SCENE", "BAD_STATE", "EXTERNAL", "EXT_HEAD", "OK", "TASK_HEAD", "USER", "finish", "tick_packed"]
