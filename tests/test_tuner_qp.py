"""The QP tuner against a second solver (quadprog via qpsolvers) and the KKT conditions."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import nnls

from softprio.errors import SolverError
from softprio.tuners import FixedWeights, QPTuner, WeightProblem


def random_problem(rng: np.random.Generator, n: int, m: int, n_eq: int = 0) -> WeightProblem:
    """Feasible by construction: the rows hold with slack at a random interior α₀."""
    A = rng.normal(size=(m, n))
    alpha0 = rng.uniform(0.2, 0.8, n)
    upper = A @ alpha0 + rng.uniform(0.0, 0.5, m)
    lower = np.where(rng.random(m) < 0.3, A @ alpha0 - rng.uniform(0.0, 0.5, m), -np.inf)
    lower[:n_eq] = upper[:n_eq] = A[:n_eq] @ alpha0
    return WeightProblem(rng.normal(size=n), A, lower, upper, [f"r{i}" for i in range(m)], rng.uniform(0, 1, n))


def kkt_residual(H: np.ndarray, f: np.ndarray, problem: WeightProblem, x: np.ndarray, tol: float = 1e-7) -> float:
    """Largest violation of the KKT conditions at x, with multipliers found independently
    by non-negative least squares on the active constraints."""
    n = x.size
    A, lo, up = problem.matrix, problem.lower, problem.upper
    Ax = A @ x
    primal = max(
        0.0,
        float(np.max(Ax - up, initial=0)),
        float(np.max(lo - Ax, initial=0)),
        float(np.max(-x, initial=0)),
        float(np.max(x - 1, initial=0)),
    )
    # Active constraints as outward normals g with gᵀx = bound; stationarity:
    # H x + f + Σ λ_k g_k = 0, λ ≥ 0 (equalities: two opposite normals).
    normals = [A[i] for i in range(A.shape[0]) if Ax[i] >= up[i] - tol]
    normals += [-A[i] for i in range(A.shape[0]) if Ax[i] <= lo[i] + tol]
    normals += [np.eye(n)[i] for i in range(n) if x[i] >= 1 - tol]
    normals += [-np.eye(n)[i] for i in range(n) if x[i] <= tol]
    grad = H @ x + f
    if not normals:
        return max(primal, float(np.abs(grad).max()))
    G = np.array(normals).T
    _, residual = nnls(G, -grad)
    return max(primal, residual)


@pytest.mark.parametrize("q_rule,smoothing", [("adaptive", 0.0), ("fixed", 0.0), ("adaptive", 0.5), ("fixed", 2.0)])
@pytest.mark.parametrize("n", [2, 4, 6, 10])
def test_daqp_matches_quadprog_and_kkt(rng: np.random.Generator, n: int, q_rule: str, smoothing: float) -> None:
    daqp_tuner = QPTuner(q_rule=q_rule, q_fixed=0.05, smoothing=smoothing)
    quadprog_tuner = QPTuner(q_rule=q_rule, q_fixed=0.05, smoothing=smoothing, solver="quadprog")
    for _ in range(25):
        problem = random_problem(rng, n, m=3 * n, n_eq=1 if n > 2 else 0)
        a, b = daqp_tuner.solve(problem), quadprog_tuner.solve(problem)
        assert a.status == b.status == "optimal"
        np.testing.assert_allclose(a.alpha, b.alpha, atol=1e-6)
        H, f = daqp_tuner.hessian_and_gradient(problem)
        assert kkt_residual(H, f, problem, a.alpha) < 1e-6


def test_adaptive_q_is_bang_bang_without_constraints(rng: np.random.Generator) -> None:
    """The paper's Q_ii = 0.5|c_i| makes the unconstrained optimum α_i = −sign(c_i)."""
    c = rng.normal(size=8)
    problem = WeightProblem(c, np.zeros((0, 8)), np.zeros(0), np.zeros(0), [], np.full(8, 0.5))
    alpha = QPTuner().solve(problem).alpha
    np.testing.assert_allclose(alpha, (c < 0).astype(float), atol=1e-6)


def test_smoothing_pulls_towards_previous_alpha(rng: np.random.Generator) -> None:
    c = rng.normal(size=5)
    prev = rng.uniform(0, 1, 5)
    problem = WeightProblem(c, np.zeros((0, 5)), np.zeros(0), np.zeros(0), [], prev)
    steps = [np.abs(QPTuner(smoothing=s).solve(problem).alpha - prev).max() for s in (0.0, 1.0, 100.0)]
    assert steps[0] > steps[1] > steps[2]
    assert steps[2] < 0.02


def test_infeasible_problem_is_relaxed_and_counted() -> None:
    # α₁ + α₂ ≥ 3 is impossible with α ∈ [0, 1]².
    A = np.array([[1.0, 1.0], [1.0, -1.0]])
    problem = WeightProblem(
        np.array([0.1, -0.1]),
        A,
        np.array([3.0, -np.inf]),
        np.array([np.inf, 0.5]),
        ["impossible", "fine"],
        np.zeros(2),
    )
    for solver in ("daqp", "quadprog"):
        result = QPTuner(solver=solver).solve(problem)
        assert result.status == "relaxed"
        np.testing.assert_allclose(result.alpha, [1.0, 1.0], atol=1e-6)
        assert result.slack == pytest.approx(1.0, abs=1e-6)


def test_slack_weights_choose_which_row_gives_way() -> None:
    # Two contradictory rows: α ≥ 0.8 and α ≤ 0.2. The heavier row holds.
    A = np.array([[1.0], [1.0]])
    lower, upper = np.array([0.8, -np.inf]), np.array([np.inf, 0.2])
    problem = WeightProblem(np.zeros(1), A, lower, upper, ["a", "b"], np.zeros(1), slack_weights=np.array([100.0, 1.0]))
    assert QPTuner(q_rule="fixed").solve(problem).alpha[0] > 0.75


def test_unknown_solver_is_a_clear_error() -> None:
    with pytest.raises(SolverError, match="not available"):
        QPTuner(solver="no-such-solver")


def test_fixed_weights() -> None:
    problem = WeightProblem(np.zeros(3), np.zeros((0, 3)), np.zeros(0), np.zeros(0), [], np.zeros(3))
    np.testing.assert_array_equal(FixedWeights().solve(problem).alpha, np.ones(3))
    np.testing.assert_array_equal(FixedWeights([0.2, 0.5, 1.0]).solve(problem).alpha, [0.2, 0.5, 1.0])
    with pytest.raises(ValueError, match=r"in \[0, 1\]"):
        FixedWeights([1.5, 0.0, 0.0])
    with pytest.raises(ValueError, match="3 tasks"):
        FixedWeights([0.5]).solve(problem)


def infeasible_problem(rng: np.random.Generator, n: int, m: int) -> WeightProblem:
    """Many satisfiable rows (an equality among them) plus two that no α in [0, 1] meets, whose
    slack is cheaper than the others' (as a scene's few conflicting rows: clearance against the
    acceleration limits)."""
    A = rng.normal(size=(m, n))
    alpha0 = rng.uniform(0.2, 0.8, n)
    upper = A @ alpha0 + rng.uniform(0.0, 0.3, m)
    lower = np.where(rng.random(m) < 0.3, A @ alpha0 - rng.uniform(0.0, 0.3, m), -np.inf)
    lower[0] = upper[0] = A[0] @ alpha0
    A[-2:] = np.abs(A[-2:])
    upper[-2:], lower[-2:] = np.inf, A[-2:].sum(axis=1) + rng.uniform(0.1, 0.5, 2)
    return WeightProblem(rng.normal(size=n), A, lower, upper, [f"r{i}" for i in range(m)],
                         np.clip(alpha0 + rng.normal(0, 0.1, n), 0, 1),
                         slack_weights=np.r_[rng.uniform(50.0, 100.0, m - 2), 0.01, 0.02])  # fmt: skip


@pytest.mark.parametrize("n,m", [(3, 12), (6, 40), (10, 60)])
def test_relaxed_working_set_is_the_full_relaxed_optimum(rng: np.random.Generator, n: int, m: int) -> None:
    """Slack first on the rows the previous weights miss, more where multipliers ask: the same
    weights and slacks as the one-slack-per-row problem solved whole (DAQP without multipliers,
    and quadprog), in fewer iterations."""
    from softprio.tuners.solvers import solve_daqp

    def whole(*args):  # no multipliers: the tuner solves the full relaxed problem
        return solve_daqp(*args)

    working, full, second = QPTuner(q_rule="fixed"), QPTuner(q_rule="fixed", backend=whole), QPTuner(
        q_rule="fixed", solver="quadprog")  # fmt: skip
    fewer = 0
    for _ in range(20):
        problem = infeasible_problem(rng, n, m)
        a, b, c = working.solve(problem), full.solve(problem), second.solve(problem)
        assert a.status == b.status == c.status == "relaxed"
        np.testing.assert_allclose(a.alpha, b.alpha, atol=1e-9)
        np.testing.assert_allclose(a.alpha, c.alpha, atol=1e-6)
        assert a.slack == pytest.approx(b.slack, abs=1e-9)
        assert a.violated_rows == b.violated_rows
        fewer += a.iterations < b.iterations
    assert fewer >= 15


def test_relaxed_working_set_grows_where_the_previous_weights_mislead() -> None:
    """α_prev meets row 'b', but the optimum needs slack there too: b's multiplier exceeds its
    slack's slope at 0, so b joins the set and the answer is the full problem's."""
    from softprio.tuners.solvers import solve_daqp

    A = np.array([[1.0], [1.0]])
    lower, upper = np.array([0.9, -np.inf]), np.array([np.inf, 0.5])  # a: α ≥ 0.9 with slack; b: α ≤ 0.5
    problem = WeightProblem(np.zeros(1), A, lower + np.array([0.3, 0.0]), upper, ["a", "b"], np.array([0.2]),
                            slack_weights=np.array([1.0, 1.0]))  # fmt: skip
    a = QPTuner(q_rule="fixed").solve(problem)
    b = QPTuner(q_rule="fixed", backend=lambda *args: solve_daqp(*args)).solve(problem)
    assert a.violated_rows == b.violated_rows == ("a", "b")
    np.testing.assert_allclose(a.alpha, b.alpha, atol=1e-9)
