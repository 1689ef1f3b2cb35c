"""Hierarchy columns and the priority rule (``tuner.columns: hierarchy``, ``tuner.q_rule:
priority``): the columns against the classical null-space formula and the ``hqp`` cascade, the
weight QP against its closed form and a second solver, and the behaviour on a UR5 scene."""

from __future__ import annotations

import json
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest

from softprio.errors import NotCompilableError, ScenarioError, SoftprioWarning
from softprio.hierarchy_columns import hierarchy_columns
from softprio.peers.hqp import REGULARISATION, HierarchyController
from softprio.runs import run_episode
from softprio.scenario import build_episode, load_scenario
from softprio.tuners.base import WeightProblem
from softprio.tuners.qp import PRIORITY_RIDGE, QPTuner

PRIORITISED = ["tuner.columns=hierarchy", "tuner.q_rule=priority", "tuner.smoothing=0"]


def test_three_tasks_give_the_classical_null_space_increments(rng: np.random.Generator) -> None:
    nv = 9
    for _ in range(10):
        J = [rng.normal(size=(3, nv)), rng.normal(size=(2, nv)), rng.normal(size=(3, nv))]
        U = rng.normal(size=(nv, 4))  # the last column stands for a sliding one: left alone
        raw = U.copy()
        hierarchy_columns(U, J, damping=0.0)
        # Siciliano-Slotine recursion with Moore-Penrose inverses (SVD), written independently.
        x, P, expected = np.zeros(nv), np.eye(nv), []
        for Jk, uk in zip(J, raw.T, strict=False):
            dk = np.linalg.pinv(Jk @ P) @ (Jk @ uk - Jk @ x)
            expected.append(dk)
            x = x + dk
            P = P - np.linalg.pinv(Jk @ P) @ (Jk @ P)
        np.testing.assert_allclose(U[:, :3], np.array(expected).T, atol=1e-10)
        np.testing.assert_array_equal(U[:, 3], raw[:, 3])
        for k in range(3):  # a lower increment leaves every higher task's J x as it was
            for i in range(k):
                assert np.abs(J[i] @ U[:, k]).max() < 1e-10
        # and the first task gets exactly what it asked for
        np.testing.assert_allclose(J[0] @ U[:, 0], J[0] @ raw[:, 0], atol=1e-10)


@pytest.mark.parametrize("level", ["acceleration", "velocity"])
def test_at_full_weight_the_columns_add_up_to_the_hqp_cascade(level: str) -> None:
    """The scene's own tasks at a posture away from singularities: Σ Δ_k over the tasks in the
    hierarchy is the strict hierarchy's command (the hqp peer's cascade, by QPs, with no hard
    rows); the joint damping task keeps its own column."""
    sc = load_scenario("paper-static-improved", [f"control.level={level}", *PRIORITISED[:1]])
    ep = build_episode(sc)
    ctrl, scene = ep.controller, ep.world.scene(0.0)
    ctrl.bind(scene)
    q = np.array(sc.start.q) + np.array([0.3, 0.2, -0.4, 0.5, 0.3, -0.2])
    v = np.full(6, 0.1)
    ctrl.robot.update(q, v)
    ctrl.columns_rule = "tasks"
    raw = ctrl.compute_columns(scene)[:, : len(ctrl.tasks)].copy()
    ctrl.columns_rule = "hierarchy"
    columns = ctrl.compute_columns(scene)[:, : len(ctrl.tasks)].copy()
    inside = [i for i, t in enumerate(ctrl.tasks) if t.in_hierarchy]
    assert [t.name for t in ctrl.tasks if not t.in_hierarchy] == ["damping"]
    damping = ctrl.task_names.index("damping")
    np.testing.assert_array_equal(columns[:, damping], raw[:, damping])
    jacobians = [np.atleast_2d(ctrl.tasks[i].terms(ctrl.robot, scene).jacobian) for i in inside]
    expected = raw[:, inside].copy()
    hierarchy_columns(expected, jacobians)
    np.testing.assert_array_equal(columns[:, inside], expected)
    cascade = HierarchyController(build_episode(sc).controller, scene)
    x, status, _, _ = cascade.solve(raw[:, inside], jacobians, np.zeros((0, 6)), np.zeros(0), np.zeros(0))
    assert status == "fixed"
    # The cascade regularises each level by ε = 1e-9 (λ = √ε here); DAQP solves it to ~1e-6.
    exact = raw[:, inside].copy()
    hierarchy_columns(exact, jacobians, damping=np.sqrt(REGULARISATION))
    np.testing.assert_allclose(exact.sum(axis=1), x, atol=1e-5 * np.abs(x).max())


def _problem(rng: np.random.Generator, n: int, ranks: np.ndarray, rows: int = 0) -> WeightProblem:
    matrix = rng.normal(size=(rows, n))
    return WeightProblem(cost=rng.normal(scale=0.3, size=n), matrix=matrix, lower=np.full(rows, -np.inf),
                         upper=np.full(rows, 0.5), row_names=[f"r{i}" for i in range(rows)],
                         alpha_prev=rng.uniform(size=n), ranks=ranks)  # fmt: skip


def test_the_priority_rule_without_binding_rows_is_its_closed_form(rng: np.random.Generator) -> None:
    tuner = QPTuner(q_rule="priority", priority_weight=2.0, priority_decay=0.1, smoothing=0.5)
    ranks = np.array([0.0, 1.0, 2.0, -1.0])
    for _ in range(10):
        p = _problem(rng, 4, ranks)
        rho = 2.0 * 0.1 ** np.array([0, 1, 2, 0]) * (ranks >= 0)
        r = 0.5
        # min Σ (ρ+ridge+r) α² − (2ρ + 2 r α_prev − c) α, box [0, 1]
        expected = np.clip((2 * rho + 2 * r * p.alpha_prev - p.cost) / (2 * (rho + PRIORITY_RIDGE + r)), 0, 1)
        np.testing.assert_allclose(tuner.solve(p).alpha, expected, atol=1e-9)


def test_the_priority_rule_with_rows_matches_a_second_solver(rng: np.random.Generator) -> None:
    qpsolvers = pytest.importorskip("qpsolvers")
    tuner = QPTuner(q_rule="priority")
    for _ in range(10):
        p = _problem(rng, 5, np.array([0.0, 1.0, 2.0, 3.0, -1.0]), rows=3)
        result = tuner.solve(p)
        if result.status != "optimal":
            continue
        H, f = tuner.hessian_and_gradient(p)
        x = qpsolvers.solve_qp(H, f, p.matrix, p.upper, lb=np.zeros(5), ub=np.ones(5), solver="quadprog")
        np.testing.assert_allclose(result.alpha, x, atol=1e-7)


def test_the_priority_rule_needs_the_ranks() -> None:
    p = WeightProblem(np.zeros(2), np.zeros((0, 2)), np.zeros(0), np.zeros(0), [], np.zeros(2))
    with pytest.raises(Exception, match="ranks"):
        QPTuner(q_rule="priority").solve(p)


def test_on_the_paper_scene_it_converges_faster_and_keeps_the_clearance() -> None:
    default = run_episode(load_scenario("paper-static-improved")).summary
    prioritised = run_episode(load_scenario("paper-static-improved", PRIORITISED)).summary
    t_default, t_new = default["time_to_converge_s"], prioritised["time_to_converge_s"]
    assert t_new is not None and t_default is not None
    assert t_new < 0.75 * t_default, (t_new, t_default)
    assert prioritised["min_margin_m"] >= -1e-3
    assert prioritised["qp"]["relaxed_ticks"] == 0


def test_it_ticks_compiled_and_a_user_task_in_the_hierarchy_is_named() -> None:
    from softprio.controller import SoftPriorityController
    from softprio.encoding import USER, CompiledForm
    from softprio.tasks import FramePositionTask
    from softprio.tasks.frame_position import rows as position_rows

    summary = run_episode(load_scenario("paper-static-improved", [*PRIORITISED, "control.duration=1"])).summary
    assert summary["implementation"] == "compiled"

    class MyPosition(FramePositionTask):  # the built-in's math as a user's own kind
        rows = staticmethod(position_rows)

        def compiled_form(self, slots):
            return CompiledForm(USER, slots.frame(self.frame), slots.target(self.target))

    ep = build_episode(load_scenario("paper-static-improved", PRIORITISED))
    base = ep.controller
    old = base.tasks[0]
    tasks = [MyPosition(old.name, old.frame, old.target, old.kp, old.kd, old.damping), *base.tasks[1:]]
    args = (base.robot, tasks, base.objectives, base.constraints, base.tuner, base.dt, base.level,
            base.limits, base.safety)  # fmt: skip
    scene, q, v = ep.world.scene(0.0), ep.plant.q.copy(), np.zeros(6)
    strict = SoftPriorityController(*args, implementation="compiled", columns="hierarchy")
    with pytest.raises(NotCompilableError, match=r"hierarchy columns with task 'position'"):
        strict.tick(q, v, scene)
    auto = SoftPriorityController(*args, columns="hierarchy")
    with pytest.warns(SoftprioWarning, match=r"hierarchy columns"):
        auto.tick(q, v, scene)
    assert auto.implementation.startswith("reference")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        auto.tick(q, v, scene)  # warned once


def test_scenario_fields_and_the_command_line(tmp_path: Path) -> None:
    with pytest.raises(ScenarioError, match="hierarchy"):
        load_scenario("paper-static-improved", ["tuner.method=hqp", "tuner.columns=hierarchy"])
    with pytest.raises(ScenarioError, match="q_rule"):
        load_scenario("paper-static-improved", ["tuner.q_rule=priorty"])
    with pytest.raises(ValueError, match="columns"):
        ep = build_episode(load_scenario("paper-static-improved"))
        c = ep.controller
        type(c)(c.robot, c.tasks, c.objectives, c.constraints, c.tuner, c.dt, columns="nullspace")
    out = tmp_path / "run"
    exe = Path(sys.executable).with_name("softprio")
    sets = [a for s in PRIORITISED for a in ("--set", s)]
    proc = subprocess.run([str(exe), "run", "paper-static-improved", *sets, "--duration", "1", "--out", str(out),
                           "--no-figures", "--quiet"], capture_output=True, text=True, timeout=300)  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    summary = json.loads((out / "summary.json").read_text())
    assert summary["ticks"] == 100 and summary["implementation"] == "compiled"
    assert "columns: hierarchy" in (out / "scenario.yaml").read_text()
