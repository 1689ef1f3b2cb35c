"""Stall recovery (softprio.recovery): the online stall rule is the offline one, the recovery
term's QP cost is its predicted rate, a constrained local minimum is left for a witness
posture checked independently, and a run without a stall is untouched."""

from __future__ import annotations

import json

import numpy as np
import pinocchio as pin
import pytest

from softprio.errors import ScenarioError
from softprio.recovery import CLEARANCE, GOAL_FRACTION, LIMIT_MARGIN, SLACK, find_witness
from softprio.runs import run_episode
from softprio.scenario import build_episode, load_scenario
from softprio.stall import POSITION_TOLERANCE, StallMonitor, stall_mask

#: static-placements-whole-arm's episode 49: without the recovery the tool rests 0.1 m short in
#: a constrained local minimum (a local solve from there lowers f only from 0.0069 to 0.0049).
LOCAL_MINIMUM = ["world.obstacles.ball.motion.position=[0.6096688895339062, -0.3945513550777403, 0.2408890753713901]"]


def test_the_online_stall_monitor_gives_the_offline_mask(rng: np.random.Generator) -> None:
    dt, n = 0.01, 900
    # Errors that fall, plateau, creep and converge: every branch of the rule.
    t = np.arange(n) * dt
    position = np.where(t < 2, 0.1 - 0.04 * t, 0.02) + np.where(t > 5, -0.003 * (t - 5), 0.0)
    position = np.clip(position + rng.normal(scale=2e-4, size=n), 0.0, None)
    alignment = np.where(t < 6, 0.03, 0.001) + rng.normal(scale=1e-3, size=n)
    errors = np.column_stack([position, alignment])
    kinds = ["target_distance", "axis_alignment"]
    offline = stall_mask(errors, kinds, dt)
    monitor = StallMonitor(kinds, dt)
    online = np.array([monitor.update(e) for e in errors])
    np.testing.assert_array_equal(online, offline)
    assert 50 < offline.sum() < n - 100  # the mask is neither empty nor everything


def test_the_recovery_term_costs_its_predicted_rate() -> None:
    """While recovering, the QP's cost of column i grows by Δt ∂f/∂q u_i for f = w‖q − q_g‖:
    checked against a central finite difference of f along each column (reference tick)."""
    sc = load_scenario("paper-static-whole-arm", [*LOCAL_MINIMUM, "control.implementation=reference"])
    ep = build_episode(sc)
    ctrl, scene = ep.controller, ep.world.scene(0.0)
    ctrl.bind(scene)
    q = ep.robot.joint_positions(ep.plant.q) + 0.05
    q_goal = q + np.array([0.3, -0.2, 0.1, 0.0, 0.25, -0.1])
    v = np.zeros(ep.robot.nv)
    ep.robot.update(q, v)
    U = ctrl.compute_columns(scene)
    plain = ctrl.build_problem(scene)[0].cost.copy()
    ctrl.recovery.goal[0], ctrl.recovery.goal[1:] = 1.0, q_goal
    recovering = ctrl.build_problem(scene)[0].cost
    f = lambda x: float(np.linalg.norm(x - q_goal))  # noqa: E731
    for i in range(len(ctrl.tasks)):
        h = 1e-6
        rate = (f(q + h * U[:, i]) - f(q - h * U[:, i])) / (2 * h)
        assert recovering[i] - plain[i] == pytest.approx(sc.control.dt * rate, rel=1e-6, abs=1e-12)
    assert np.abs(recovering - plain).max() > 1e-3  # the term is not negligible here


def test_a_constrained_local_minimum_is_left_for_a_checked_witness() -> None:
    stuck = run_episode(load_scenario("paper-static-whole-arm", [*LOCAL_MINIMUM, "safety.recover=false"])).summary
    position = next(o for o in stuck["objectives"].values() if o["type"] == "target_distance")
    assert position["final_error"] > 0.09
    assert stuck["recovery"]["searches"] == 0 and not stuck["recovery"]["enabled"]

    sc = load_scenario("paper-static-whole-arm", LOCAL_MINIMUM)
    result = run_episode(sc)
    s = result.summary
    position = next(o for o in s["objectives"].values() if o["type"] == "target_distance")
    assert position["final_error"] < 0.005
    assert s["min_margin_m"] > -1e-4 and s["mesh"]["min_margin_m"] > -1e-4
    rec = s["recovery"]
    assert rec["enabled"] and rec["reached"] >= 1 and rec["ticks"] > 0
    first = rec["events"][0]
    assert first["found"] and first["outcome"] == "reached"
    assert result.arrays["recovering"].sum() == rec["ticks"]

    # The witness: the same search from the recorded stall posture reproduces the drive's
    # start, and Pinocchio's own frame placement puts the tool within the goal fraction.
    ep = build_episode(sc)
    scene = ep.world.scene(0.0)
    ep.controller.bind(scene)
    k = round(first["t_s"] / sc.control.dt) - 1
    q_stall = result.arrays["q"][k]
    found = find_witness(ep.robot, ep.controller.objectives, ep.controller.constraints, scene, q_stall)
    assert found.found and found.margin_m >= CLEARANCE - SLACK
    assert np.linalg.norm(np.asarray(found.q) - q_stall) == pytest.approx(first["distance_rad"], abs=1e-6)
    model = ep.robot.model
    data = model.createData()
    pin.framesForwardKinematics(model, data, np.asarray(found.q))
    tool = data.oMf[model.getFrameId("tool0")].translation
    goal = np.asarray(scene.targets["goal"][0])
    assert np.linalg.norm(tool - goal) <= GOAL_FRACTION * POSITION_TOLERANCE + 1e-6
    lim = ep.robot.limits
    assert np.all(np.asarray(found.q) >= lim.q_min + LIMIT_MARGIN - 1e-9)
    assert np.all(np.asarray(found.q) <= lim.q_max - LIMIT_MARGIN + 1e-9)


def test_without_a_stall_the_recovery_changes_nothing() -> None:
    on = run_episode(load_scenario("paper-static-improved", ["control.duration=4.0"]))
    off = run_episode(load_scenario("paper-static-improved", ["control.duration=4.0", "safety.recover=false"]))
    assert on.summary["recovery"]["searches"] == 0 and on.summary["stall"]["ticks"] == 0
    for name in ("q", "alpha", "command"):
        np.testing.assert_array_equal(on.arrays[name], off.arrays[name])


def test_recovery_settings_are_checked_by_name() -> None:
    with pytest.raises(ScenarioError, match=r"kinova.*nq 9 ≠ nv 6"):  # continuous joints
        build_episode(load_scenario("kinova-reach", ["safety.recover=true"]))
    with pytest.raises(ScenarioError, match="needs a posture task"):
        build_episode(load_scenario("paper-static-whole-arm", ["tasks.2={type: damping, name: calm, kd: 5.0}"]))
    with pytest.raises(ScenarioError, match="recover_after"):
        load_scenario("paper-static-improved", ["safety.recover_after=-1.0"])
    with pytest.raises(ScenarioError, match="recover_searches"):
        load_scenario("paper-static-improved", ["safety.recover_searches=0"])


def test_the_cli_reports_the_recovery(tmp_path, capsys) -> None:
    from softprio.cli import main

    args = ["run", "paper-static-whole-arm", "--out", str(tmp_path), "--quiet", "--no-figures"]
    assert main([*args, "--set", LOCAL_MINIMUM[0]]) == 0
    headline = capsys.readouterr().out
    assert "stall recovery: 1 searches, 1 reached" in headline
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["recovery"]["events"][0]["outcome"] == "reached"
    assert np.load(tmp_path / "run.npz")["recovering"].sum() == summary["recovery"]["ticks"]


def test_longest_stall_run_matches_a_tick_by_tick_count() -> None:
    """summary.stall.longest_s comes from runs.metrics.longest_run: checked against counting
    tick by tick on random masks (empty, all stalled, runs at either end)."""
    from softprio.runs.metrics import longest_run

    rng = np.random.default_rng(0)
    masks = [np.zeros(0, dtype=bool), np.ones(7, dtype=bool), np.zeros(5, dtype=bool)]
    masks += [rng.random(int(rng.integers(1, 60))) < rng.random() for _ in range(500)]
    for mask in masks:
        best = run = 0
        for stalled in mask:
            run = run + 1 if stalled else 0
            best = max(best, run)
        assert longest_run(mask) == best
