"""The compiled tick's flat arrays: which block sits where in ci (ints), cf (floats) and work
(outputs and scratch), and the encoding of a controller's tasks and functions into them.

ci starts with a header: :data:`N_SCALARS_I` ints (level, q_rule (0 adaptive, 1 fixed, 2
priority), nt (all weights), nv, no, nc, nf, m, ns (sliding columns), the address of the
hierarchy columns' adapter (0: the tasks' own columns)), then the offsets of every ci, cf and
work block (so that the tick computes none of them), then the blocks themselves. Blocks are
named by the ``I_*``, ``F_*``, ``W_*`` indices below.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from softprio.encoding import INTS, TASK_HEAD, USER, CompiledForm

#: ci blocks: task ints (n_tasks × INTS), task float offsets (n_tasks + 1), function ints
#: (objectives then constraints, × INTS), function float offsets, limit flags (4), frame
#: placement addresses (nf × 2), sliding tasks' indices, per task whether it is in the hierarchy
#: (hierarchy columns).
I_TASK, I_TPAR_O, I_FUN, I_FPAR_O, I_LIMITS, I_PLACEMENTS, I_SLIDE, I_HIER = range(8)
N_INT_BLOCKS = 8
#: cf blocks: scalars (:data:`N_SCALARS`), task floats, function floats, objectives (no × 4:
#: weight, lowest value, goal flag, Huber τ), constraints (nc × 4: gain, bound, equality flag,
#: inflation), frame support (nf × nv), limits (4 × nv: q_min, q_max, v_max, a_max), circulation.
F_SCALARS, F_TPAR, F_FPAR, F_OBJ, F_CON, F_SUPPORT, F_LIMITS, F_CIRC = range(8)
N_FLOAT_BLOCKS = 8
#: work blocks.
(W_U, W_COST, W_A, W_BL, W_BU, W_H, W_F, W_OBJ, W_CON, W_FRAME_H, W_POS, W_ROT, W_JAC, W_VEL, W_DRIFT, W_G,
 W_CGRAD, W_HJAC, W_HROWS) = range(19)  # fmt: skip
N_WORK_BLOCKS = 19
#: Scalars at the start of cf: dt, q_fixed, smoothing, slide activation, circulation κ,
#: relative smoothing (1.0) or absolute (0.0), the priority rule's weight, decay and ridge, the
#: hierarchy columns' damping. (Constants go here rather than into the kernel as globals: Numba
#: freezes a global into its cache, and a change in the module defining it would not reach it.)
N_SCALARS = 10
N_SCALARS_I = 10
HEAD = N_SCALARS_I
HEAD_F = HEAD + N_INT_BLOCKS + 1
HEAD_W = HEAD_F + N_FLOAT_BLOCKS + 1
HEADER = HEAD_W + N_WORK_BLOCKS + 1


def offsets(sizes: Sequence[int], start: int = 0) -> np.ndarray:
    """Block offsets (len(sizes) + 1) of blocks of these sizes, the first at ``start``."""
    out = np.full(len(sizes) + 1, start, dtype=np.int64)
    out[1:] += np.cumsum(np.asarray(sizes, dtype=np.int64))
    return out


def work_sizes(nt: int, nv: int, no: int, nc: int, nf: int, m: int, n_hier: int = 0) -> list[int]:
    """Sizes of the work blocks (nt = all weights: tasks and sliding columns; n_hier = tasks
    whose Jacobians the hierarchy columns keep, 0 without them: each gets hierarchy_rows(nv) × nv
    floats, and a row count)."""
    return [nv * nt, nt, m * nt, nt + m, nt + m, nt * nt, nt, 2 * no, 2 * nc,
            16 * nf, 3 * nf, 9 * nf, 6 * nv * nf, 6 * nf, 6 * nf, m * nv, nc * nv,
            n_hier * hierarchy_rows(nv) * nv, n_hier]  # fmt: skip


def hierarchy_rows(nv: int) -> int:
    """Rows kept per task Jacobian for the hierarchy columns: six, or nv for a posture task."""
    return max(6, nv)


def form_ints(form: CompiledForm, address: int = 0) -> list[int]:
    """A form's row of ints: (kind, frame, index, axis, the user function's address)."""
    return [int(form.kind), int(form.frame), int(form.index), int(form.axis), int(address)]


def task_floats(task: object, form: CompiledForm) -> np.ndarray:
    """A task's floats: (k_p, k_d, λ, λ_max, ε), then its form's own."""
    head = [task.kp, task.kd, task.damping, task.damping_max, task.singular_threshold]  # type: ignore[attr-defined]
    return np.concatenate([np.asarray(head, dtype=float), np.asarray(form.floats, dtype=float).ravel()])


def pack(
    scalars_i: Sequence[int],
    int_blocks: Sequence[np.ndarray],
    float_blocks: Sequence[np.ndarray],
    work_block_sizes: Sequence[int],
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """ci, cf, work and the cf and work offsets, from the blocks in their index order."""
    assert len(scalars_i) == N_SCALARS_I and len(int_blocks) == N_INT_BLOCKS
    assert len(float_blocks) == N_FLOAT_BLOCKS and len(work_block_sizes) == N_WORK_BLOCKS
    flat_i = [np.asarray(b, dtype=np.int64).ravel() for b in int_blocks]
    flat_f = [np.asarray(b, dtype=float).ravel() for b in float_blocks]
    oi = offsets([b.size for b in flat_i], HEADER)
    of = offsets([b.size for b in flat_f])
    ow = offsets(work_block_sizes)
    ci = np.concatenate([np.asarray(scalars_i, dtype=np.int64), oi, of, ow, *flat_i]).astype(np.int64)
    cf = np.concatenate(flat_f)
    return ci, cf, np.zeros(int(ow[-1])), of, ow


__all__ = ["HEADER", "INTS", "TASK_HEAD", "USER", "form_ints", "offsets", "pack", "task_floats", "work_sizes"]
