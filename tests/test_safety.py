"""Escape authority and sliding columns (softprio.safety): the math against independent
references (scipy's NNLS, a second QP solver, the rows themselves), δ = 0 whenever the α-QP is
feasible, the compiled tick against the reference at all three levels, and the run metrics."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import nnls

from softprio.fast import compile_controller
from softprio.fast.sliding import cone_projection as compiled_cone_projection
from softprio.runs import run_episode
from softprio.runs.metrics import stall_mask
from softprio.safety import DESCENT, DescentTerm, SafetySettings, cone_projection, sliding_columns
from softprio.scenario import build_episode, load_scenario
from softprio.tuners import QPTuner, WeightProblem
from softprio.tuners.solvers import make_qpsolvers_backend

SAFE = ["safety.escape=true", "safety.slide=true"]
#: Episode 2 of the whole-arm-moving campaign (camera off): the ball sweeps through the wrist.
CIRCLING = (
    "world.obstacles.ball.motion={type: circular, center: [0.616, -0.338, 0.305], radius: 0.126, rate: 0.968, "
    "normal: [1.777, 1.431, -0.490], phase: 2.446}"
)


@pytest.mark.parametrize("seed", range(5))
def test_cone_projection_matches_nnls(seed: int) -> None:
    rng = np.random.default_rng(seed)
    for _ in range(200):
        k = int(rng.integers(1, 6))
        G, x = rng.normal(size=(k, 6)), rng.normal(size=6)
        lam, _ = nnls(G.T, x)
        expected = x - G.T @ lam  # Moreau: x minus its projection on the polar cone
        got = cone_projection(G, x)
        np.testing.assert_allclose(got, expected, atol=1e-6)
        assert (G @ got <= 1e-7).all()
        compiled = np.zeros(6)
        compiled_cone_projection(np.ascontiguousarray(G), x, compiled)
        np.testing.assert_allclose(compiled, got, atol=1e-12)


def test_sliding_columns_keep_active_rows_and_fade_in() -> None:
    rng = np.random.default_rng(1)
    U, grads = rng.normal(size=(6, 2)), rng.normal(size=(3, 6))
    ineq = np.array([True, True, False])
    costs = np.array([-0.1, 0.05])
    circ = np.eye(6)[0]
    # Constraint 0 at the boundary, 1 beyond the activation margin, 2 an equality (never active).
    S, bonus = sliding_columns(U, costs, grads, np.array([0.0, 0.05, 0.0]), ineq, 0.02, 0.0, circ)
    assert (grads[0] @ S <= 1e-9).all()
    np.testing.assert_allclose(S, np.column_stack([cone_projection(grads[:1], U[:, i]) for i in range(2)]))
    assert not bonus.any()
    half, _ = sliding_columns(U, costs, grads, np.array([0.01, 0.05, 0.0]), ineq, 0.02, 0.0, circ)
    np.testing.assert_allclose(half, 0.5 * S)  # φ = 1 − 0.01 / 0.02
    none, _ = sliding_columns(U, costs, grads, np.array([0.03, 0.05, 0.0]), ineq, 0.02, 0.0, circ)
    assert not none.any()


def test_circulation_breaks_the_symmetric_case() -> None:
    g = np.array([[1.0, 0.0, 0.0, 0.0]])
    u = np.array([[2.0], [0.0], [0.0], [0.0]])  # pushes straight into the constraint
    circ = np.array([0.6, 0.8, 0.0, 0.0])
    S, bonus = sliding_columns(u, np.array([-0.3]), g, np.zeros(1), np.ones(1, bool), 0.02, 0.2, circ)
    assert S[0, 0] <= 1e-8 and S[1, 0] > 0  # along the boundary, not into it (to the projection damping)
    np.testing.assert_allclose(np.linalg.norm(S), 2.0)  # γ = 1, scaled to ‖u‖
    np.testing.assert_allclose(bonus, [-0.2 * 0.3])
    S0, b0 = sliding_columns(u, np.array([-0.3]), g, np.zeros(1), np.ones(1, bool), 0.02, 0.0, circ)
    assert np.abs(S0).max() < 1e-8 and not b0.any()


@pytest.mark.parametrize("seed", range(5))
def test_descent_column_decreases_the_objectives_where_projected_task_columns_do_not(seed: int) -> None:
    rng = np.random.default_rng(seed)
    found_uphill = False
    for _ in range(300):
        nv, k = 7, int(rng.integers(1, 4))
        grads, grad_f, u = rng.normal(size=(k, nv)), rng.normal(size=nv), rng.normal(size=(nv, 1))
        term = DescentTerm(grad_f, error=0.3, rate=0.0, kp=25.0, kd=10.0, damping=0.01)
        S, _ = sliding_columns(u, grad_f @ u, grads, np.zeros(k), np.ones(k, bool), 0.02, 0.0, np.eye(nv)[0], term)
        d = cone_projection(grads, -grad_f)
        assert S.shape == (nv, 2)
        assert (grads @ S[:, 1] <= 1e-7).all()  # slides: no active row is pushed
        # Moreau: ∇fᵀd = −‖d‖², so the column's rate is the PD law's −k_p e_f (damped by λ²).
        np.testing.assert_allclose(grad_f @ S[:, 1], -25.0 * 0.3 * (d @ d) / (d @ d + 1e-4), rtol=1e-6, atol=1e-9)
        found_uphill |= bool(grad_f @ u[:, 0] < 0 and grad_f @ S[:, 0] > 1e-3)
    assert found_uphill  # the case the descent column is for: a projected task column goes uphill


def test_descent_column_resolves_the_wrist_deadlock() -> None:
    """static-placements-whole-arm episode 1 with the capsule constraints: without the descent
    column the tool rests on the wrist capsule's boundary 0.37 m from the goal (every projected
    task column increases the distance there); with it, the tool reaches the goal."""
    from softprio.campaign.spec import episode_overrides, load_campaign

    _, overrides = episode_overrides(load_campaign("static-placements-whole-arm"), 1, "qp-improved")
    name = "paper-static-whole-arm-capsules"
    errors = {}
    for descent in (False, True):
        summary = run_episode(load_scenario(name, [*overrides, f"safety.slide_descent={str(descent).lower()}"])).summary
        errors[descent] = summary["objectives"]["distance_tool0_goal"]["final_error"]
        assert summary["min_margin_m"] > -1e-3
    assert errors[False] > 0.3 and errors[True] < 5e-3


def _infeasible_problem(with_escape: bool) -> WeightProblem:
    """Two columns that both push into a clearance row: no α ∈ [0, 1]² satisfies it."""
    rng = np.random.default_rng(3)
    U = rng.normal(size=(4, 2))
    g = np.array([1.0, -0.5, 0.2, 0.3])
    G = np.vstack([g, np.eye(4)])  # a clearance row, then an acceleration box
    upper = np.concatenate([[-(abs(g @ U).sum() + 1.0)], np.full(4, 3.0)])
    lower = np.concatenate([[-np.inf], np.full(4, -3.0)])
    W = np.diag([2.0, 1.0, 0.5, 0.25])
    return WeightProblem(
        cost=np.array([-0.2, 0.1]), matrix=G @ U, lower=lower, upper=upper,
        row_names=["clearance", "acc[0]", "acc[1]", "acc[2]", "acc[3]"], alpha_prev=np.zeros(2), columns=U,
        joint_rows=G if with_escape else None, escape_metric=(lambda: W) if with_escape else None,
    )  # fmt: skip


def test_escape_is_least_norm_and_satisfies_every_row() -> None:
    problem = _infeasible_problem(True)
    out = QPTuner(smoothing=0.1).solve(problem)
    assert out.status == "escape" and out.correction is not None
    cmd = problem.columns @ out.alpha + out.correction
    G = problem.joint_rows
    assert (G @ cmd <= problem.upper + 1e-9).all() and (G @ cmd >= problem.lower - 1e-9).all()
    # Least W-norm for the chosen α, checked by a second solver on the δ-only problem.
    W = problem.escape_metric()
    base = problem.columns @ out.alpha
    solve = make_qpsolvers_backend("quadprog")
    delta, _, _ = solve(W, np.zeros(4), G, problem.lower - G @ base, problem.upper - G @ base,
                        np.full(4, -1e6), np.full(4, 1e6))  # fmt: skip
    assert out.correction @ W @ out.correction <= delta @ W @ delta * (1 + 1e-3) + 1e-9
    # Without escape the same problem is relaxed (slack on the clearance row, named).
    relaxed = QPTuner(smoothing=0.1).solve(_infeasible_problem(False))
    assert relaxed.status == "relaxed" and relaxed.correction is None
    assert "clearance" in relaxed.violated_rows


def test_escape_infeasible_rows_are_named() -> None:
    problem = _infeasible_problem(True)
    problem.upper[1:] = 1e-3  # the acceleration box cannot make the clearance row either
    problem.lower[1:] = -1e-3
    out = QPTuner().solve(problem)
    assert out.status == "relaxed" and out.correction is not None and out.violated_rows


def test_delta_is_zero_whenever_the_alpha_qp_is_feasible() -> None:
    res = run_episode(load_scenario("paper-static-whole-arm", [*SAFE, CIRCLING, "control.duration=4"]))
    status, norm = res.arrays["status"], res.arrays["escape_norm"]
    assert (status == 6).any(), "the scene should need escape authority"
    assert (norm[status == 0] == 0).all()
    assert (norm[status == 6] > 0).all()
    assert res.summary["qp"]["escape_ticks"] == int((status == 6).sum())


def test_escape_keeps_the_whole_arm_out_where_the_mixture_cannot() -> None:
    before = run_episode(load_scenario("paper-static-whole-arm", ["safety.escape=false", "safety.slide=false",
                                                                  CIRCLING, "control.duration=10"]))  # fmt: skip
    now = run_episode(load_scenario("paper-static-whole-arm", [*SAFE, CIRCLING, "control.duration=10"]))
    assert before.summary["qp"]["relaxed_ticks"] > 0 and before.summary["min_margin_m"] < -0.004
    assert now.summary["qp"]["relaxed_ticks"] == 0
    assert now.summary["min_margin_m"] > -1e-3 and now.summary["mesh"]["min_margin_m"] > -1e-3


LEVELS = {
    "acceleration": ("paper-static-whole-arm", [*SAFE, CIRCLING]),
    "velocity": (
        "paper-static-whole-arm",
        [*SAFE, CIRCLING, "control.level=velocity", "tasks.0.kp=2", "tasks.1.kp=2", "tasks.2.kp=2"],
    ),
    "torque": ("ur5-static-torque", [*SAFE, CIRCLING]),
    "identity-metric": ("paper-static-whole-arm", [*SAFE, CIRCLING, "safety.escape_metric=identity"]),
}


@pytest.mark.parametrize("level", list(LEVELS))
def test_compiled_matches_reference_with_safety_on(level: str) -> None:
    name, overrides = LEVELS[level]
    sc = load_scenario(name, [*overrides, "control.duration=10"])
    ep = build_episode(sc)
    ep.controller.bind(ep.world.scene(0.0))
    fast = compile_controller(build_episode(sc).controller, ep.world.scene(0.0))
    assert fast.slide_idx.size == 3 and fast.slide_idx[-1] == DESCENT and fast.escape
    rng = np.random.default_rng(0)
    statuses, slid, descended = set(), False, False
    # Identical states from the reference's own closed loop, perturbed so that constraints are
    # approached fast (escape ticks) and sliding columns are active.
    for k in range(round(sc.control.duration / sc.control.dt)):
        t = k * sc.control.dt
        q, v = ep.plant.q.copy(), ep.plant.v.copy()
        scene = ep.sensor.measure(t)
        a = ep.controller.tick(q, v, scene)
        b = fast.tick(q, v, scene)
        assert a.result.status == b.result.status
        np.testing.assert_allclose(b.alpha, a.alpha, atol=1e-9)
        np.testing.assert_allclose(b.command, a.command, atol=1e-9 * (1 + np.abs(a.command).max()))
        statuses.add(a.result.status)
        slid |= bool(np.abs(ep.controller.columns[:, -3:-1]).max() > 0)
        descended |= bool(np.abs(ep.controller.columns[:, -1]).max() > 0)
        ep.plant.step(a.command)
        if level != "torque" and k % 50 == 0:
            ep.plant.v = ep.plant.v + 0.05 * rng.normal(size=ep.plant.v.size)
    assert slid and descended
    if level in ("acceleration", "torque"):
        assert "escape" in statuses


def test_stall_mask_and_summary() -> None:
    meta = {"dt": 0.1, "objectives": [{"type": "target_distance"}]}
    err = np.concatenate([np.linspace(0.5, 0.3, 20), np.full(30, 0.3), np.linspace(0.3, 0.0, 10), np.zeros(5)])
    mask = stall_mask({"objective_error": err[:, None]}, meta)
    assert not mask[:20].any()
    assert mask[30:50].all()  # 1 s window inside the plateau
    assert not mask[-5:].any()  # converged
    res = run_episode(load_scenario("paper-static-improved", ["control.duration=3"]))
    assert res.summary["stall"]["at_end"] is False
    assert set(res.summary["stall"]) == {"ticks", "time_s", "longest_s", "at_end"}


def test_unreachable_goal_is_classified() -> None:
    inside = "world.obstacles.ball.motion={type: static, position: [0.6, -0.45, 0.11]}"  # 5 cm from the goal
    sc = load_scenario("paper-static-improved", [inside, "control.duration=0.5"])
    goal = run_episode(sc).summary["goal"]
    assert goal["reachable"] is False and "clearance_tool0_ball" in goal["reasons"][0]
    assert run_episode(load_scenario("paper-static-improved", ["control.duration=0.5"])).summary["goal"]["reachable"]


def test_safety_settings_reject_bad_values() -> None:
    with pytest.raises(ValueError, match="slide_activation"):
        SafetySettings(slide_activation=float("nan"))
    with pytest.raises(ValueError, match="escape_metric"):
        SafetySettings(escape_metric="mass")  # type: ignore[arg-type]
    from softprio.errors import ScenarioError

    with pytest.raises(ScenarioError, match="slide_tasks"):
        build_episode(load_scenario("paper-static-improved", ["safety.slide=true", "safety.slide_tasks=[nope]"]))
    with pytest.raises(ScenarioError, match="circulation_direction"):
        build_episode(load_scenario("paper-static-improved", ["safety.circulation_direction=[1, 0]"]))
