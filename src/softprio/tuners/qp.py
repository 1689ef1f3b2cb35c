"""The paper's real-time QP weight tuner (eq. 13, with eq. 15 limits and 0 ≤ α ≤ 1).

    min_α  αᵀQα + cᵀα + (α − α_prev)ᵀ R (α − α_prev)
    s.t.   lower ≤ A α ≤ upper,   0 ≤ α ≤ 1

Q rules (``q_rule``):
- ``adaptive`` — the authors' prototype: Q_ii = 0.5·|c_i| + 1e-10. Its unconstrained
  optimum is α_i = −sign(c_i), so without smoothing α switches between 0 and 1.
- ``fixed`` — Q = q_fixed·I.
- ``priority`` — a pull of each task's weight towards 1 that weakens with its rank r_i (its
  task's place in the task order, ``WeightProblem.ranks``): the term Σ ρ_i (α_i − 1)² with
  ρ_i = priority_weight · priority_decay^r_i, plus PRIORITY_RIDGE·‖α‖² (sliding columns have
  no rank: only the ridge and c act on them). The one-step rate cᵀα alone rewards a column
  only while it speeds the objectives up, so a task's braking (its own damping near the
  goal) gets weight 0 and the arm overshoots, then the weight returns: with the adaptive Q
  the weights switch between 0 and 1 and the arm takes several times the task's own
  settling time to converge. With the pull, a task keeps its full weight unless the rows or the
  objectives ask otherwise, and a higher task gives way last. Meant with hierarchy columns
  (``columns: hierarchy``, :mod:`softprio.hierarchy_columns`), whose sum at α = 1 is the
  strict hierarchy's command.
R penalises the change of α between ticks (0 = the paper), by ``smoothing_rule``:
- ``absolute`` — R = smoothing·I.
- ``relative`` — R_ii = smoothing·(0.5·|c_i| + RELATIVE_FLOOR): the same scale as the adaptive Q,
  so the weights follow their optimum through a first-order filter whose speed does not depend
  on the cost's magnitude (with the adaptive Q an unconstrained weight moves 1/(1 + smoothing)
  of the way to α_i = −sign(c_i) per tick). With an absolute R and the half-squared objective,
  whose gradient vanishes at the goal, c → 0 near the goal and the weights freeze wherever they
  were: damping and posture stay off and the arm's self-motion is left undamped.

Infeasible problems are solved again with one slack s ≥ 0 per row,
lower − s ≤ A α ≤ upper + s, penalised by slack_weight·Σ w_j (s_j² + s_j) with the problem's
per-row ``slack_weights`` w (the controller weights acceleration-limit rows 100 times less
than clearance, position and velocity rows: a brief excess of acceleration is the least
harmful violation); the tick is reported
``relaxed``. If even that fails, α_prev is kept (``fallback``). The result is never NaN.

Escape authority (when the problem carries ``escape_metric`` and ``joint_rows`` G): an
infeasible tick is first solved as

    min_{α, δ}  ½ δᵀ W δ + μ (½ αᵀ H α + fᵀ α) + ½ ρ_α ‖α‖²
    s.t.        lower ≤ A α + G δ ≤ upper,   0 ≤ α ≤ 1

(μ, ρ_α in :mod:`softprio.safety`), the command becoming U α + δ (status ``escape``). Only
when that is infeasible too does slack enter, on the same problem (status ``relaxed``, δ kept,
the rows that needed slack named in ``violated_rows``). Rows with a speed-dependent tightening
(``WeightProblem.loosening``) give it up before that: the escape problem is solved once more with
their upper bounds raised by it, so that slack, if still needed, measures violations of the safety
distances themselves (the rows named in ``loosened_rows``).
"""

from __future__ import annotations

from typing import Literal

import numpy as np

from softprio.errors import SolverError
from softprio.params import LiveParameters
from softprio.safety import ESCAPE_OBJECTIVE_WEIGHT, ESCAPE_RIDGE
from softprio.tuners.base import TuningResult, WeightProblem, WeightTuner
from softprio.tuners.relaxation import escape_problem, relaxed_problem, relaxed_problem_on_rows
from softprio.tuners.solvers import Backend, DualBackend, get_backend, with_duals

QRule = Literal["adaptive", "fixed", "priority"]
SmoothingRule = Literal["absolute", "relative"]

#: Floor of the relative smoothing's scale (units of c): keeps R > 0 where c_i = 0.
RELATIVE_FLOOR = 1e-6
#: The priority rule's ridge on every weight: keeps H positive definite for the sliding
#: columns and the lowest ranks.
PRIORITY_RIDGE = 1e-4
#: An infeasible tick's relaxed problem first gives slack to the rows within this of their bound
#: (or beyond it) at the previous weights (units of the rows), then to rows whose multipliers ask.
WORKING_SET_MARGIN = 1e-9
#: Solves of the working-set relaxed problem before the full one is solved instead.
WORKING_SET_ROUNDS = 4


class QPTuner(LiveParameters, WeightTuner):
    """Weights by a small QP per tick, solved by DAQP (default) or any qpsolvers backend;
    ``backend``, if given, is the solve function (:mod:`softprio.tuners.solvers`) in place of
    ``solver``'s."""

    name = "qp"
    supports_safety = True

    def __init__(
        self,
        q_rule: QRule = "adaptive",
        q_fixed: float = 1e-3,
        smoothing: float = 0.0,
        solver: str = "daqp",
        slack_weight: float = 1e4,
        smoothing_rule: SmoothingRule = "absolute",
        backend: Backend | None = None,
        priority_weight: float = 1.0,
        priority_decay: float = 0.03,
    ) -> None:
        if q_rule not in ("adaptive", "fixed", "priority"):
            raise ValueError(f"q_rule must be 'adaptive', 'fixed' or 'priority', got {q_rule!r}")
        if not (np.isfinite(priority_weight) and priority_weight > 0) or not 0 < priority_decay <= 1:
            raise ValueError(f"priority_weight must be finite and > 0 and priority_decay in (0, 1], got "
                             f"{priority_weight}, {priority_decay}")  # fmt: skip
        if q_rule == "fixed" and not q_fixed > 0:
            raise ValueError("q_fixed must be > 0 (Q must be positive definite)")
        if not (np.isfinite(smoothing) and smoothing >= 0) or not (np.isfinite(slack_weight) and slack_weight > 0):
            raise ValueError("smoothing must be finite and ≥ 0, slack_weight finite and > 0")
        if smoothing_rule not in ("absolute", "relative"):
            raise ValueError(f"smoothing_rule must be 'absolute' or 'relative', got {smoothing_rule!r}")
        self.smoothing_rule = smoothing_rule
        self.q_rule = q_rule
        self.q_fixed = float(q_fixed)
        self.priority_weight = float(priority_weight)
        self.priority_decay = float(priority_decay)
        self.smoothing = float(smoothing)
        self.solver = solver
        self.slack_weight = float(slack_weight)
        self._backend = get_backend(solver) if backend is None else backend
        #: Whether every solve goes to DAQP as :func:`~softprio.tuners.solvers.solve_daqp` does (the
        #: compiled tick then calls DAQP's C entry point on the same data).
        self.native_daqp = solver == "daqp" and backend is None

    def quadratic(self, cost: np.ndarray) -> np.ndarray:
        """Diagonal of Q for this tick's linear cost c (adaptive and fixed rules; the priority
        rule's is :meth:`priority_pull` plus its ridge)."""
        if self.q_rule == "adaptive":
            return 0.5 * np.abs(cost) + 1e-10
        if self.q_rule == "priority":
            return np.full(cost.size, PRIORITY_RIDGE)
        return np.full(cost.size, self.q_fixed)

    def priority_pull(self, problem: WeightProblem) -> np.ndarray:
        """ρ (n_t,): the priority rule's pull of each weight towards 1, by its rank."""
        if problem.ranks is None:
            raise SolverError("q_rule 'priority' needs the weights' ranks (WeightProblem.ranks), which a "
                              "controller sets")  # fmt: skip
        ranks = np.asarray(problem.ranks, dtype=float)
        return np.where(ranks >= 0, self.priority_weight * self.priority_decay ** np.maximum(ranks, 0.0), 0.0)

    def smoothing_weights(self, cost: np.ndarray) -> np.ndarray:
        """Diagonal of R for this tick's linear cost c."""
        if self.smoothing_rule == "relative":
            return self.smoothing * (0.5 * np.abs(cost) + RELATIVE_FLOOR)
        return np.full(cost.size, self.smoothing)

    def hessian_and_gradient(self, problem: WeightProblem) -> tuple[np.ndarray, np.ndarray]:
        """H and f of the solver's form ½ αᵀHα + fᵀα."""
        r = self.smoothing_weights(problem.cost)
        diag = 2.0 * (self.quadratic(problem.cost) + r)
        gradient = problem.cost - 2.0 * r * problem.alpha_prev
        if self.q_rule == "priority":  # + Σ ρ_i (α_i − 1)², constants dropped
            rho = self.priority_pull(problem)
            diag = diag + 2.0 * rho
            gradient = gradient - 2.0 * rho
        return np.diag(diag), gradient

    def solve(self, problem: WeightProblem) -> TuningResult:
        n = problem.n_weights
        H, f = self.hessian_and_gradient(problem)
        lb, ub = np.zeros(n), np.ones(n)
        x, iters, elapsed = self._backend(H, f, problem.matrix, problem.lower, problem.upper, lb, ub)
        if x is not None:
            return TuningResult(np.clip(x, 0.0, 1.0), "optimal", 0.0, elapsed, iters)
        return self.solve_infeasible(problem, elapsed, iters)

    def solve_infeasible(
        self, problem: WeightProblem, elapsed: float = 0.0, iters: int = 0, backend: Backend | None = None
    ) -> TuningResult:
        """The answer for a problem already known to be infeasible as posed (the compiled tick
        calls this after its own solve failed): escape authority, else slack, else fallback.
        ``elapsed`` [s] and ``iters`` of the failed solve are added to the result's; ``backend``
        solves in place of the tuner's own (the compiled tick's native DAQP: the same answer)."""
        solve = self._backend if backend is None else backend
        n = problem.n_weights
        H, f = self.hessian_and_gradient(problem)
        lb, ub = np.zeros(n), np.ones(n)
        A, nd = problem.matrix, 0
        if problem.escape_metric is not None and problem.joint_rows is not None:
            W = np.ascontiguousarray(problem.escape_metric(), dtype=float)
            nd = W.shape[0]
            H, f, A, lb, ub = escape_problem(H, f, np.ascontiguousarray(A), np.ascontiguousarray(problem.joint_rows), W,
                                             ESCAPE_OBJECTIVE_WEIGHT, ESCAPE_RIDGE, lb, ub)  # fmt: skip
            z, it2, el2 = solve(H, f, A, problem.lower, problem.upper, lb, ub)
            iters, elapsed = iters + it2, elapsed + el2
            if z is not None:
                return TuningResult(np.clip(z[:n], 0.0, 1.0), "escape", 0.0, elapsed, iters, z[n:].copy())
        loosened: tuple[str, ...] = ()
        upper = problem.upper
        if problem.loosening is not None and problem.loosening.any():
            # Give up the speed-dependent extra room first, then (slack) the safety distances.
            loosened = tuple(problem.row_names[i] for i in np.flatnonzero(problem.loosening > 0))
            upper = problem.upper + problem.loosening
            if nd:
                z, it2, el2 = solve(H, f, A, problem.lower, upper, lb, ub)
                iters, elapsed = iters + it2, elapsed + el2
                if z is not None:
                    return TuningResult(np.clip(z[:n], 0.0, 1.0), "escape", 0.0, elapsed, iters, z[n:].copy(),
                                        loosened_rows=loosened)  # fmt: skip
        start = np.concatenate([np.clip(problem.alpha_prev, 0.0, 1.0), np.zeros(nd)])
        z, slack, iters2, elapsed2 = self._solve_relaxed(H, f, A, problem.lower, upper, problem.slack_weights, lb, ub,
                                                         solve, start)  # fmt: skip
        total = elapsed + elapsed2
        if z is None:
            return TuningResult(np.clip(problem.alpha_prev, 0.0, 1.0), "fallback", np.inf, total, iters)
        violated = tuple(problem.row_names[i] for i in np.flatnonzero(slack > 1e-9))
        correction = z[n:].copy() if nd else None
        return TuningResult(
            np.clip(z[:n], 0.0, 1.0), "relaxed", float(slack.max(initial=0.0)), total, iters + iters2, correction,
            violated, loosened,
        )  # fmt: skip

    def _solve_relaxed(
        self, H: np.ndarray, f: np.ndarray, A: np.ndarray, lower: np.ndarray, upper: np.ndarray,
        slack_weights: np.ndarray | None, lb: np.ndarray, ub: np.ndarray, solve: Backend,
        start: np.ndarray | None = None,
    ) -> tuple[np.ndarray | None, np.ndarray, int, float]:
        """The problem min ½xᵀHx + fᵀx, lower ≤ A x ≤ upper, lb ≤ x ≤ ub with one slack per row,
        penalised by slack_weight · w (s² + s) (w = ``slack_weights``, default 1); returns (x or
        None, slack per row, iterations, time).

        With a backend that returns multipliers and a ``start`` point, slack is first given only
        to the rows that ``start`` does not satisfy (:meth:`_solve_relaxed_on_rows`), which
        reaches the same optimum in a fraction of the iterations."""
        n, m = f.size, A.shape[0]
        w = np.ones(m) if slack_weights is None else slack_weights
        rho = self.slack_weight * w
        iters, elapsed = 0, 0.0
        dual = with_duals(solve)
        if dual is not None and start is not None:
            x, slack, iters, elapsed = self._solve_relaxed_on_rows(H, f, A, lower, upper, rho, lb, ub, dual, start)
            if x is not None:
                return x, slack, iters, elapsed
        H2, f2, A2, lo2, up2, lb2, ub2 = relaxed_problem(np.ascontiguousarray(H), f, np.ascontiguousarray(A), lower,
                                                         upper, rho, lb, ub)  # fmt: skip
        x, iters2, elapsed2 = solve(H2, f2, A2, lo2, up2, lb2, ub2)
        iters, elapsed = iters + iters2, elapsed + elapsed2
        if x is None:
            return None, np.full(m, np.inf), iters, elapsed
        return x[:n], np.maximum(x[n:], 0.0), iters, elapsed

    @staticmethod
    def _solve_relaxed_on_rows(
        H: np.ndarray, f: np.ndarray, A: np.ndarray, lower: np.ndarray, upper: np.ndarray, rho: np.ndarray,
        lb: np.ndarray, ub: np.ndarray, solve: DualBackend, start: np.ndarray,
    ) -> tuple[np.ndarray | None, np.ndarray, int, float]:
        """The relaxed problem with slack on a working set of rows, the others hard.

        Why it is the same optimum: the relaxed problem is convex, and a row without slack is a
        slack held at 0. The restricted optimum is therefore the full one exactly when holding
        those slacks at 0 costs nothing, i.e. when every hard row's multiplier |λ_j| is at most
        the penalty's slope at s_j = 0, ρ_j (KKT of the full problem in s_j). Rows that break
        this join the set and the problem is solved again; after :data:`WORKING_SET_ROUNDS`
        rounds, or when the restricted problem is infeasible, (None, ...) sends the caller to
        the full problem. Why: DAQP starts from the unconstrained optimum, where every slack
        is negative, and spends one iteration per row bringing it to 0 (about 80 iterations,
        1 ms, on a cell scene's 61 rows) where usually one or two rows need slack."""
        m = A.shape[0]
        residual = A @ start
        rows = np.flatnonzero((residual > upper - WORKING_SET_MARGIN) | (residual < lower + WORKING_SET_MARGIN))
        iters, elapsed = 0, 0.0
        for _ in range(WORKING_SET_ROUNDS):
            problem = relaxed_problem_on_rows(np.ascontiguousarray(H), f, np.ascontiguousarray(A), lower, upper, rho,
                                              lb, ub, rows.astype(np.int64))  # fmt: skip
            x, lam, it, el = solve(*problem)
            iters, elapsed = iters + it, elapsed + el
            if x is None or lam is None:
                break
            hard = np.ones(m, dtype=bool)
            hard[rows] = False
            held = np.zeros(m)
            held[hard] = np.abs(lam[2 * rows.size:])
            join = np.flatnonzero(held > rho * (1.0 + 1e-9))
            if join.size == 0:
                slack = np.zeros(m)
                slack[rows] = np.maximum(x[f.size:], 0.0)
                return x[:f.size], slack, iters, elapsed
            rows = np.union1d(rows, join)
        return None, np.full(m, np.inf), iters, elapsed


def make_tuner(method: str, **settings: object) -> WeightTuner:
    """A tuner by method name (``qp`` or ``fixed``) with its settings."""
    from softprio.tuners.fixed import FixedWeights

    if method == "qp":
        return QPTuner(**settings)  # type: ignore[arg-type]
    if method == "fixed":
        return FixedWeights(settings.get("weights"))  # type: ignore[arg-type]
    raise SolverError(f"unknown tuning method {method!r}; choose qp or fixed")
