"""Constrained hierarchy columns (``tuner.columns: constrained``): each level against a second QP
solver and its KKT conditions, the unconstrained case against the hierarchy columns, the sum at
full weight against the ``hqp`` peer's cascade, the fallbacks when the rows cannot all hold, and
the behaviour on a UR5 scene beside hqp."""

from __future__ import annotations

import numpy as np
import pytest

from softprio.constrained_columns import constrained_hierarchy_columns, level_bounds, level_problem
from softprio.errors import ScenarioError
from softprio.fast import compile_controller, fast_controller
from softprio.hierarchy_columns import HIERARCHY_DAMPING, hierarchy_columns
from softprio.linalg import null_space
from softprio.peers.hqp import REGULARISATION, HierarchyController
from softprio.runs import run_episode
from softprio.scenario import build_episode, load_scenario
from softprio.tuners.solvers import make_qpsolvers_backend

CONSTRAINED = ["tuner.columns=constrained", "tuner.q_rule=priority", "tuner.smoothing=0"]


def random_rows(rng: np.random.Generator, nv: int, m: int, x0: np.ndarray) -> tuple[np.ndarray, ...]:
    """m rows that hold at x0 with some room, a third of them two-sided."""
    G = rng.normal(size=(m, nv))
    upper = G @ x0 + rng.uniform(0.05, 0.5, m)
    lower = np.where(rng.random(m) < 0.3, G @ x0 - rng.uniform(0.05, 0.5, m), -np.inf)
    return G, lower, upper


def kkt_residual(H, f, A, lo, up, z, tol: float = 1e-8) -> float:
    """Largest violation of the KKT conditions of min ½zᵀHz + fᵀz, lo ≤ Az ≤ up at z, with
    multipliers found independently by non-negative least squares on the active rows."""
    from scipy.optimize import nnls

    Az = A @ z
    primal = max(0.0, float(np.max(Az - up, initial=0)), float(np.max(lo - Az, initial=0)))
    normals = [A[i] for i in range(A.shape[0]) if Az[i] >= up[i] - tol]
    normals += [-A[i] for i in range(A.shape[0]) if Az[i] <= lo[i] + tol]
    grad = H @ z + f
    if not normals:
        return max(primal, float(np.abs(grad).max()))
    _, residual = nnls(np.array(normals).T, -grad)
    return max(primal, residual)


def test_without_binding_rows_the_columns_are_the_hierarchy_columns(rng: np.random.Generator) -> None:
    nv = 8
    for _ in range(10):
        J = [rng.normal(size=(3, nv)), None, rng.normal(size=(2, nv)), rng.normal(size=(2, nv))]
        U = rng.normal(size=(nv, 5))
        expected, got = U.copy(), U.copy()
        hierarchy_columns(expected, J)
        G = rng.normal(size=(4, nv))
        far = np.full(4, 1e6)
        assert constrained_hierarchy_columns(got, J, G, -far, far) == "posed"
        np.testing.assert_allclose(got, expected, atol=1e-9)
        np.testing.assert_array_equal(got[:, 1], U[:, 1])  # no Jacobian: its own column
        np.testing.assert_array_equal(got[:, 4], U[:, 4])  # beyond the tasks (a sliding column)


def test_each_level_is_its_qp_optimum_and_the_sum_keeps_the_rows(rng: np.random.Generator) -> None:
    """Every level's z against Clarabel (interior point) on the same level problem; the levels above keep what they
    had (J_i Δ_k = 0, i < k); Σ Δ_k meets every row, which the plain hierarchy does not."""
    second = make_qpsolvers_backend("clarabel")
    nv, binding = 7, 0
    for _ in range(15):
        J = [rng.normal(size=(3, nv)), rng.normal(size=(2, nv)), rng.normal(size=(1, nv))]
        U = rng.normal(size=(nv, 3)) * 2.0
        G, lower, upper = random_rows(rng, nv, 10, np.zeros(nv))
        own, got, plain = U.copy(), U.copy(), U.copy()
        assert constrained_hierarchy_columns(got, J, G, lower, upper) == "posed"
        hierarchy_columns(plain, J)
        x, N = np.zeros(nv), np.eye(nv)
        for k in range(3):
            H, f, GN = level_problem(J[k], N, own[:, k], x, G, HIERARCHY_DAMPING)
            lo_k, up_k = level_bounds(G, x, lower, upper, k == 0)
            z, _, _ = second(H, f, GN, lo_k, up_k, np.full(nv, -1e6), np.full(nv, 1e6))
            scale = 1.0 + np.abs(got[:, k]).max()
            np.testing.assert_allclose(got[:, k], N @ z[: N.shape[1]], atol=1e-4 * scale)  # an interior point's
            np.testing.assert_allclose(z[N.shape[1] :], 0.0, atol=1e-6)  # the padding stays 0
            ours = np.linalg.lstsq(N, got[:, k], rcond=None)[0]
            assert kkt_residual(H, f, GN, lo_k, up_k, np.r_[ours, np.zeros(nv - N.shape[1])]) < 1e-7 * scale
            x = x + got[:, k]
            N = null_space(J[k], N)
            for i in range(k):
                assert np.abs(J[i] @ got[:, k]).max() < 1e-8
        total = got.sum(axis=1)
        assert (G @ total <= upper + 1e-8).all() and (G @ total >= lower - 1e-8).all()
        binding += bool((G @ plain.sum(axis=1) > upper + 1e-6).any())
    assert binding >= 5  # the rows did bind on most draws


def test_rows_that_cannot_all_hold_are_loosened_then_widened(rng: np.random.Generator) -> None:
    nv = 5
    J = [rng.normal(size=(3, nv)), rng.normal(size=(2, nv))]
    U = rng.normal(size=(nv, 2))
    G = np.vstack([np.eye(nv)[0], -np.eye(nv)[0], np.eye(nv)[1:]])  # x_0 ≤ −1 and −x_0 ≤ −1: x_0 ≥ 1
    lower, upper = np.full(G.shape[0], -np.inf), np.r_[-1.0, -1.0, np.ones(nv - 1)]
    loosen = np.r_[3.0, 0.0, np.zeros(nv - 1)]  # x_0 ≤ 2 once the tightening is given up
    got = U.copy()
    assert constrained_hierarchy_columns(got, J, G, lower, upper, loosen) == "loosened"
    x = got.sum(axis=1)
    assert 1.0 - 1e-8 <= x[0] <= 2.0 + 1e-8
    got = U.copy()
    assert constrained_hierarchy_columns(got, J, G, lower, upper) == "relaxed"
    x = got.sum(axis=1)
    assert x[0] == pytest.approx(0.0, abs=2e-5)  # the least violation splits the conflict evenly (± the margin)
    assert np.isfinite(got).all()


def test_at_full_weight_the_columns_add_up_to_the_hqp_cascade_with_its_rows() -> None:
    """At a UR5 state next to the ball, where the clearance and acceleration rows bind: Σ Δ_k is
    the hqp peer's command (its cascade with the same rows; damping λ = √ε as its ε)."""
    sc = load_scenario("paper-static-improved", CONSTRAINED)
    ep = build_episode(sc)
    ctrl, scene = ep.controller, ep.world.scene(0.0)
    ctrl.bind(scene)
    q = np.array(sc.start.q) + np.array([0.35, 0.25, -0.1, 0.0, 0.0, 0.0])
    v = np.array([1.5, 1.0, 0.5, 0.0, 0.0, 0.0])
    ctrl.robot.update(q, v)
    ctrl.columns_rule = "tasks"
    raw = ctrl.compute_columns(scene)[:, : len(ctrl.tasks)].copy()
    G, lower, upper, _, loosening, _ = ctrl.joint_rows(scene)
    inside = [i for i, t in enumerate(ctrl.tasks) if t.in_hierarchy]
    jacobians = [np.atleast_2d(ctrl.tasks[i].terms(ctrl.robot, scene).jacobian) for i in inside]
    plain = raw[:, inside].copy()
    hierarchy_columns(plain, jacobians)
    assert (G @ plain.sum(axis=1) > upper + 1e-6).any()  # the rows bind here
    got = raw[:, inside].copy()
    status = constrained_hierarchy_columns(got, jacobians, G, lower, upper, loosening, damping=np.sqrt(REGULARISATION))
    assert status == "posed"
    x, hqp_status, _, _ = HierarchyController(build_episode(sc).controller, scene).solve(
        raw[:, inside], jacobians, G, lower, upper)  # fmt: skip
    assert hqp_status == "fixed"
    np.testing.assert_allclose(got.sum(axis=1), x, atol=1e-4 * np.abs(x).max())


@pytest.mark.parametrize(
    "scene,extra,tol",
    [
        ("paper-static-improved", [], 1e-9),
        ("paper-static-improved", ["control.level=velocity"], 1e-9),
        ("ur5-static-torque", [], 1e-8),  # torques [N·m] of order 100
        ("paper-static-whole-arm", [], 1e-8),
    ],
)
def test_compiled_and_reference_ticks_agree(scene: str, extra: list[str], tol: float) -> None:
    """Both paths on the same states (the compiled one's), every tick of 1.5 s: the cascade by
    DAQP's C entry point and Numba's SVD against daqp.solve and NumPy's."""
    sc = load_scenario(scene, [*CONSTRAINED, "tuner.priority_decay=1.0", "safety.slide=false", *extra])
    ep, twin = build_episode(sc), build_episode(sc)
    fast = compile_controller(ep.controller, ep.world.scene(0.0))
    assert ep.controller.cascade_counts == {}  # the priming tick is not counted
    worst = 0.0
    for k in range(round(1.5 / sc.control.dt)):
        q, v, scene_k = ep.plant.q.copy(), ep.plant.v.copy(), ep.world.scene(k * sc.control.dt)
        a, b = fast.tick(q, v, scene_k), twin.controller.reference_tick(q, v, scene_k)
        np.testing.assert_allclose(fast.U, twin.controller.columns, atol=tol * max(1.0, np.abs(fast.U).max()))
        worst = max(worst, float(np.abs(a.command - b.command).max()))
        ep.plant.step(a.command)
    assert worst < tol
    assert ep.controller.cascade_counts == twin.controller.cascade_counts
    assert sum(twin.controller.cascade_counts.values()) == k + 1


def test_the_api_and_the_scenario_select_constrained_columns() -> None:
    sc = load_scenario("paper-static-improved", [*CONSTRAINED, "control.duration=0.3"])
    ep = build_episode(sc)
    controller = fast_controller(ep.controller, ep.world.scene(0.0))
    assert type(controller).__name__ == "CompiledController"
    assert ep.controller.columns_rule == "constrained"
    run = run_episode(sc)
    assert run.summary["implementation"] == "compiled"
    with pytest.raises(ValueError, match="'tasks', 'hierarchy' or 'constrained'"):
        type(ep.controller)(ep.controller.robot, ep.controller.tasks, [], [], ep.controller.tuner, 0.01,
                            columns="cascade")  # fmt: skip
    with pytest.raises(ScenarioError, match="constrained"):
        load_scenario("paper-static-improved", ["tuner.columns=constrained", "tuner.method=hqp"])


@pytest.mark.slow
def test_on_the_paper_scene_it_converges_as_fast_as_the_strict_hierarchy() -> None:
    """The arm passes the ball as hqp does instead of braking at it: hierarchy columns took
    2.12 s here, the constrained ones take hqp's time (within 5 %) and keep the clearance."""
    base = load_scenario("paper-static-improved")
    hqp = run_episode(load_scenario("paper-static-improved", ["tuner.method=hqp"])).summary
    hierarchy = run_episode(load_scenario("paper-static-improved", ["tuner.columns=hierarchy", *CONSTRAINED[1:]]))
    constrained = run_episode(load_scenario("paper-static-improved", CONSTRAINED)).summary
    assert base.tuner.columns == "tasks"
    assert constrained["time_to_converge_s"] <= 1.05 * hqp["time_to_converge_s"]
    assert hierarchy.summary["time_to_converge_s"] > 1.2 * hqp["time_to_converge_s"]
    assert constrained["min_margin_m"] > 0.0


def test_rows_that_hold_only_together_keep_the_first_level(rng: np.random.Generator) -> None:
    """Two rows pinning x_0 = 0 between them (as a joint at its limit pins it with its velocity and
    acceleration rows): no room inside them, so the first level keeps them as posed rather than
    give the task nothing (on Talos such ticks had slowed the arm from 1.5 s to 2.2 s)."""
    nv = 5
    J = [rng.normal(size=(3, nv))]
    U = rng.normal(size=(nv, 1))
    G = np.vstack([np.eye(nv)[0], -np.eye(nv)[0]])
    lower, upper = np.full(2, -np.inf), np.zeros(2)
    got = U.copy()
    assert constrained_hierarchy_columns(got, J, G, lower, upper) == "posed"
    assert abs(got[0, 0]) < 1e-9 and np.abs(got[1:, 0]).max() > 1e-3
    # the best the task can do with x_0 held at 0
    A = J[0][:, 1:]
    best = np.linalg.solve(A.T @ A + HIERARCHY_DAMPING**2 * np.eye(nv - 1), A.T @ (J[0] @ U[:, 0]))
    np.testing.assert_allclose(got[1:, 0], best, atol=1e-6)
