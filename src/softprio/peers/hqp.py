"""Peer method ``hqp``: strict priorities instead of soft weights, as a lexicographic cascade of
QPs (DAQP) in nested null spaces.

Priority 0 is every row of softprio's weight QP, in joint space (:meth:`SoftPriorityController.joint_space_rows`:
the clearance constraints with their gains and tightening, the joint position / velocity /
acceleration / viability limits and, at torque level, the effort limits), as hard inequalities on
x = q̈ (q̇ at velocity level). Then each task in the scenario's order: task k asks J_k x = J_k u_k,
with u_k its own column (the least-squares command softprio would weight, eq. 5-7, so gains,
references and damping are the scenario's). Level k solves

    min_z ½‖J_k N z − (J_k u_k − J_k x)‖² + ½ε‖z‖²   s.t.  lower ≤ G (x + N z) ≤ upper,

then x ← x + N z and N ← N · null(J_k N): later tasks act only where earlier ones leave freedom,
and every level keeps the hard rows. Why a cascade rather than DAQP's own hierarchical mode or
TSID: the cascade's levels are plain QPs whose solutions the tests check level by level (KKT of
each, and that no lower level changes a higher level's J x), it needs no second task formulation
(TSID would re-express every task), and it runs at the three control levels on the same rows.

When the hard rows alone are infeasible, x minimises their violation (penalised slack, like the
weight QP's relaxed ticks) and the tasks follow in what null space is left; the tick is counted
as ``relaxed`` with the rows that needed slack.
"""

from __future__ import annotations

import time

import numpy as np

from softprio.controller import SoftPriorityController, TickOutput, check_joint_state
from softprio.linalg import null_space
from softprio.peers.common import evaluations
from softprio.scene import Scene
from softprio.tuners import TuningResult
from softprio.tuners.solvers import solve_daqp

#: ε of each level's ½ε‖z‖²: picks the least-norm z among a rank-deficient level's optima.
REGULARISATION = 1e-9
#: Weight of the hard rows' slack when they are infeasible (per unit of the row), as the weight QP's.
SLACK_WEIGHT = 1e4


class HierarchyController:
    """Ticks like a softprio controller with the strict hierarchy above in place of the weight
    QP; ``base`` is the scenario's controller (its tasks, constraints and rows)."""

    def __init__(self, base: SoftPriorityController, scene: Scene) -> None:
        self.base, self.robot, self.dt = base, base.robot, base.dt
        base.bind(scene)
        self.status_counts: dict[str, int] = {}
        self.alpha = np.ones(base.n_weights)
        self.levels: list[tuple[np.ndarray, np.ndarray]] = []  # (J_k, target J_k u_k) of the last tick

    def solve(self, U: np.ndarray, jacobians: list[np.ndarray], G: np.ndarray, lower: np.ndarray,
              upper: np.ndarray) -> tuple[np.ndarray, str, np.ndarray, float]:  # fmt: skip
        """The cascade on columns U (nv, n_tasks) with task Jacobians and hard rows; returns
        (x, status, slack per hard row, solver time [s])."""
        nv = U.shape[0]
        x, N, spent = np.zeros(nv), np.eye(nv), 0.0
        slack = np.zeros(lower.size)
        status = "fixed"
        # Is the hard set feasible at all? (the first level's QP would fail otherwise)
        probe, _, t = solve_daqp(np.eye(nv) * REGULARISATION, np.zeros(nv), G, lower, upper,
                                 np.full(nv, -1e30), np.full(nv, 1e30))  # fmt: skip
        spent += t
        if probe is None:
            x, slack, t = self._least_violation(G, lower, upper)
            spent += t
            status = "relaxed"
            lower, upper = lower - slack, upper + slack  # what is achievable stays hard below
        self.levels = []
        for k in range(U.shape[1]):
            J = jacobians[k]
            target = J @ U[:, k]
            self.levels.append((J, target))
            if N.shape[1] == 0 or J.shape[0] == 0:
                continue
            A = J @ N
            b = target - J @ x
            m = N.shape[1]
            H = A.T @ A + REGULARISATION * np.eye(m)
            f = -A.T @ b
            GN = G @ N
            z, _, t = solve_daqp(H, f, GN, lower - G @ x, upper - G @ x, np.full(m, -1e30), np.full(m, 1e30))
            spent += t
            if z is not None:  # z = 0 is feasible, so a failure is numerical: keep x, go on
                x = x + N @ z
            N = null_space(J, N)
        return x, status, slack, spent

    @staticmethod
    def _least_violation(G, lower, upper) -> tuple[np.ndarray, np.ndarray, float]:
        nv, m = G.shape[1], G.shape[0]
        n = nv + m
        H = np.zeros((n, n))
        H[:nv, :nv] = REGULARISATION * np.eye(nv)
        H[nv:, nv:] = 2.0 * SLACK_WEIGHT * np.eye(m)
        f = np.concatenate([np.zeros(nv), np.full(m, SLACK_WEIGHT)])
        A = np.block([[G, np.eye(m)], [G, -np.eye(m)]])
        lo = np.concatenate([lower, np.full(m, -np.inf)])
        up = np.concatenate([np.full(m, np.inf), upper])
        lb = np.concatenate([np.full(nv, -1e30), np.zeros(m)])
        sol, _, t = solve_daqp(H, f, A, lo, up, lb, np.full(n, 1e30))
        if sol is None:
            return np.zeros(nv), np.zeros(m), t
        return sol[:nv], np.maximum(sol[nv:], 0.0), t

    def tick(self, q: np.ndarray, v: np.ndarray, scene: Scene) -> TickOutput:
        """The hierarchy's command for joint state (q, q̇) and the measured scene."""
        start = time.perf_counter()
        check_joint_state(self.robot, q, v)
        base, robot = self.base, self.robot
        scene, fallback = base.checked_scene(scene)
        robot.update(q, v)
        U = base.compute_columns(scene)[:, : len(base.tasks)].copy()  # the tasks' own columns
        jacobians = [np.atleast_2d(task.terms(robot, scene).jacobian) for task in base.tasks]
        G, lower, upper, names = base.joint_space_rows(scene)
        x, status, slack, spent = self.solve(U, jacobians, G, lower, upper)
        self.status_counts[status] = self.status_counts.get(status, 0) + 1
        command = x
        if base.level == "torque":  # joint_space_rows computed M and h for the effort rows
            command = robot.mass_matrix @ x + robot.bias
        obj, err, con, margins = evaluations(base, scene)
        violated = tuple(n for n, s in zip(names, slack, strict=True) if s > 1e-9)
        result = TuningResult(self.alpha.copy(), status, float(slack.max(initial=0.0)), spent,
                              violated_rows=violated)  # fmt: skip
        return TickOutput(command, self.alpha.copy(), result, obj, err, con, margins, fallback,
                          time.perf_counter() - start, x)  # fmt: skip
