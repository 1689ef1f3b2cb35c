"""The peer method ``hqp``: a lexicographic cascade of DAQP QPs, checked against the classical
null-space formula and, level by level, against a second solver (quadprog via qpsolvers)."""

from __future__ import annotations

import numpy as np
import pytest

from softprio.peers.hqp import HierarchyController
from softprio.runs import run_episode
from softprio.scenario import build_episode, load_scenario


@pytest.fixture
def cascade() -> HierarchyController:
    ep = build_episode(load_scenario("paper-static"))
    return HierarchyController(ep.controller, ep.world.scene(0.0))


def test_without_rows_the_cascade_is_the_null_space_projection(cascade, rng: np.random.Generator) -> None:
    nv = 7
    free = np.zeros((0, nv))
    for _ in range(10):
        J1, J2 = rng.normal(size=(3, nv)), rng.normal(size=(2, nv))
        U = rng.normal(size=(nv, 2))
        t1, t2 = J1 @ U[:, 0], J2 @ U[:, 1]
        x, status, _, _ = cascade.solve(U, [J1, J2], free, np.zeros(0), np.zeros(0))
        P1 = np.eye(nv) - np.linalg.pinv(J1) @ J1
        x1 = np.linalg.pinv(J1) @ t1
        expected = x1 + np.linalg.pinv(J2 @ P1) @ (t2 - J2 @ x1)
        assert status == "fixed"
        # Each level's Hessian AᵀA + εI has eigenvalues ε = 1e-9 off A's row space: DAQP's
        # solution is good to ~1e-6 there, the projection formula's to rounding.
        np.testing.assert_allclose(x, expected, atol=1e-5)


def test_each_level_is_optimal_given_the_ones_above(cascade, rng: np.random.Generator) -> None:
    """Level 1's residual is the least any x within the rows reaches (a second solver says);
    level 2's the least among those x that keep level 1's J₁x."""
    qpsolvers = pytest.importorskip("qpsolvers")
    nv = 6
    for _ in range(10):
        J1, J2 = rng.normal(size=(2, nv)), rng.normal(size=(3, nv))
        U = rng.normal(size=(nv, 2)) * 3.0
        G = rng.normal(size=(4, nv))
        lower, upper = np.full(4, -1.0), np.full(4, 1.0)  # x = 0 is inside: feasible
        x, status, _, _ = cascade.solve(U, [J1, J2], G, lower, upper)
        assert status == "fixed"
        assert (G @ x <= upper + 1e-7).all() and (G @ x >= lower - 1e-7).all()
        t1, t2 = J1 @ U[:, 0], J2 @ U[:, 1]
        Gi, hi = np.vstack([G, -G]), np.concatenate([upper, -lower])
        P = J1.T @ J1 + 1e-9 * np.eye(nv)
        x1 = qpsolvers.solve_qp(P, -J1.T @ t1, Gi, hi, solver="quadprog")
        assert np.linalg.norm(J1 @ x - t1) == pytest.approx(np.linalg.norm(J1 @ x1 - t1), abs=1e-5)
        P2 = J2.T @ J2 + 1e-9 * np.eye(nv)
        x2 = qpsolvers.solve_qp(P2, -J2.T @ t2, Gi, hi, J1, J1 @ x, solver="quadprog")
        assert np.linalg.norm(J2 @ x - t2) == pytest.approx(np.linalg.norm(J2 @ x2 - t2), abs=1e-5)


def test_infeasible_hard_rows_are_relaxed_and_named(cascade) -> None:
    G = np.array([[1.0, 0, 0], [1.0, 0, 0]])
    x, status, slack, _ = cascade.solve(np.zeros((3, 1)), [np.eye(3)], G, np.array([1.0, -np.inf]),
                                        np.array([np.inf, -1.0]))  # fmt: skip
    assert status == "relaxed" and slack.max() == pytest.approx(1.0, abs=1e-6) and abs(x[0]) < 1e-6


def test_hqp_runs_the_whole_arm_and_torque_scenes_within_the_rows() -> None:
    result = run_episode(load_scenario("paper-static-whole-arm", ["tuner.method=hqp", "control.duration=3.0"]))
    assert result.meta["implementation"].startswith("hqp")
    assert result.arrays["margin_true"].min() > -1e-3
    assert result.arrays["objective_error"][-1, 0] < 0.005
    a_max = build_episode(load_scenario("paper-static-whole-arm")).robot.limits.a_max
    assert (np.abs(result.arrays["command"]) <= a_max + 1e-6).all()
    assert result.summary["joint_limits"]["max_excursion"] == 0.0
    torque = run_episode(load_scenario("ur5-static-torque", ["tuner.method=hqp", "control.duration=0.5"]))
    assert torque.summary["physics"]["min_margin_m"] > -1e-3
    assert torque.summary["torque"]["ticks_over_limit"] == 0


def test_peers_are_built_by_method_name() -> None:
    """Every scenario method that is not a tuner is a registered peer; the registry builds it
    with the note a run records, and refuses a name it does not know."""
    from typing import get_args

    from softprio.errors import ScenarioError
    from softprio.peers import PEERS, make_peer
    from softprio.scenario.schema import TunerSpec

    assert set(get_args(TunerSpec.model_fields["method"].annotation)) - set(PEERS) == {"qp", "fixed", "bo", "learned"}
    ep = build_episode(load_scenario("paper-static", ["tuner.method=hqp"]))
    peer, note = make_peer("hqp", ep.controller, ep.world)
    assert isinstance(peer, HierarchyController) and note == "hqp (lexicographic DAQP cascade)"
    with pytest.raises(ScenarioError, match="unknown peer method 'qp'"):
        make_peer("qp", ep.controller, ep.world)
