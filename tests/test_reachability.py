"""Objective tolerances (Huber shaping) and the whole-robot goal reachability of campaigns."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from softprio.campaign import load_campaign, run_campaign, summarize_campaign
from softprio.campaign.reachability import check_reachability
from softprio.campaign.spec import episode_overrides
from softprio.objectives import Clearance, Objective, TargetDistance
from softprio.runs.reachability import posture_search
from softprio.scenario import build_episode, load_scenario

#: A ball 9 cm beside and 6 cm above panda-static's goal: the goal point is 10.8 cm from its
#: centre (outside the 10 cm safety distance), but the hand above the TCP cannot fit.
BLOCKED = [0.35, 0.54, 0.31]
FREE = [0.6, 0.0, 0.3]


def test_tolerance_shapes_an_objective_like_a_huber_loss() -> None:
    tau = 0.01
    shaped = Objective(TargetDistance("tool0", "goal"), 2.0, tau)
    for e in (0.0, 0.002, 0.0099, 0.01, 0.0101, 0.3):
        slope, excess = shaped.shaped(e)
        expected = 0.5 * e * e / tau if e < tau else e - 0.5 * tau
        assert excess == pytest.approx(expected, abs=1e-15)
        h = 1e-7  # the slope is the shaped excess's derivative (finite differences)
        lo = max(e - h, 0.0)
        assert slope == pytest.approx((shaped.shaped(e + h)[1] - shaped.shaped(lo)[1]) / (e + h - lo), abs=1e-5)
        assert shaped.cost(e) == pytest.approx(2.0 * expected, abs=1e-15)
    assert shaped.shaped(tau - 1e-12)[1] == pytest.approx(shaped.shaped(tau)[1], abs=1e-10)  # continuous at τ
    plain = Objective(TargetDistance("tool0", "goal"), 2.0)
    assert plain.shaped(0.004) == (1.0, 0.004) and plain.cost(0.004) == 2.0 * 0.004
    # A function without a lowest value (a clearance) is not a goal: τ leaves it alone.
    assert Objective(Clearance("tool0", "ball"), 1.0, 0.5).shaped(-0.2) == (1.0, -0.2)
    with pytest.raises(ValueError, match="tolerance"):
        Objective(TargetDistance("tool0", "goal"), 1.0, -0.1)


def test_tolerance_scales_the_weight_qp_cost_by_the_slope() -> None:
    """Within τ the position term's share of the QP's linear cost is (d/τ) of the unshaped one."""
    costs = {}
    for tau in (0.0, 5.0):  # 5 m: the start is well inside the fading band
        sc = load_scenario("panda-static", ["objectives.1.weight=0.0", f"objectives.0.tolerance={tau}",
                                            "control.implementation=reference"])  # fmt: skip
        ep = build_episode(sc)
        ctrl = ep.controller
        ctrl.bind(ep.world.scene(0.0))
        ep.robot.update(ep.plant.q, ep.plant.v)
        ctrl.compute_columns(ep.world.scene(0.0))
        problem, values, *_ = ctrl.build_problem(ep.world.scene(0.0))
        costs[tau], distance = problem.cost[: len(ctrl.tasks)].copy(), values[0]
    assert np.abs(costs[0.0]).max() > 1e-6
    np.testing.assert_allclose(costs[5.0], costs[0.0] * distance / 5.0, rtol=1e-9, atol=1e-15)


def _episode(ball: list[float]):
    ep = build_episode(load_scenario("panda-static", [f"world.obstacles.ball.motion.position={ball}"]))
    ep.controller.bind(ep.world.scene(0.0))
    return ep


def test_posture_search_witness_keeps_every_constraint_and_meets_the_tolerances() -> None:
    ep = _episode(FREE)
    scene = ep.world.scene(0.0)
    found = posture_search(ep, scene, 0.005, 0.02, 0.001)
    assert found.found and found.starts >= 1
    # Checked on a fresh episode with Pinocchio's own frame placement, not the search's cache.
    check = _episode(FREE)
    q = np.asarray(found.q)
    robot = check.robot
    lim = robot.limits
    assert np.all(q >= lim.q_min) and np.all(q <= lim.q_max)
    tcp = robot.frame_placement(q, "panda_hand_tcp")
    assert np.linalg.norm(tcp.translation - np.array([0.35, 0.45, 0.25])) <= 0.005
    assert 1.0 + tcp.rotation[:, 2] @ np.array([0.0, 0.0, 1.0]) <= 0.02
    check.controller.bind(scene)
    robot.update(q, np.zeros(robot.nv))
    margins = [c.margin(c.function.evaluate(robot, scene).value) for c in check.controller.constraints]
    assert min(margins) >= -0.001


def test_posture_search_finds_nothing_where_the_hand_cannot_fit_beside_the_ball() -> None:
    ep = _episode(BLOCKED)
    scene = ep.world.scene(0.0)
    goal, ball = np.array([0.35, 0.45, 0.25]), np.array(BLOCKED)
    assert np.linalg.norm(goal - ball) > 0.1  # the goal point itself is clear
    result = posture_search(ep, scene, 0.005, 0.02, 0.001)
    assert not result.found and result.starts == 16
    assert result.position_m > 0.005 or result.alignment > 0.02 or result.margin_m < -0.001


def test_a_campaign_counts_a_scene_unreachable_only_when_no_method_reached_it_and_no_posture_exists(
    tmp_path: Path,
) -> None:
    spec_path = tmp_path / "reach.yaml"
    spec_path.write_text(
        "name: reach\nbase: panda-static\nepisodes: 4\nseed: 1\nduration: 0.2\n"
        f"vary:\n  world.obstacles.ball.motion.position: {{type: choice, values: [{BLOCKED}, {FREE}]}}\n"
        "methods:\n  fixed: {set: [tuner.method=fixed]}\n  slow: {set: [tuner.method=fixed, tasks.0.kp=5.0, objectives.0.form=half_squared]}\n"
    )
    spec = load_campaign(str(spec_path))
    out = run_campaign(spec, tmp_path / "out", workers=0, progress=False)
    before = summarize_campaign(out)["methods"]["fixed"]
    assert before["reachable"] == 4 and before["success_rate"] == 0.0  # 0.2 s: nothing converges
    verdicts = check_reachability(spec, out)
    blocked = []
    for e in range(4):
        draw = next(o for o in episode_overrides(spec, e, "fixed")[1] if o.startswith("world.obstacles.ball"))
        ball = json.loads(draw.split("=", 1)[1])
        blocked.append(ball == BLOCKED)
        assert verdicts[f"fixed/{e}"] is verdicts[f"slow/{e}"] is (ball != BLOCKED)
    assert any(blocked) and not all(blocked)
    after = summarize_campaign(out)
    assert after["methods"]["fixed"]["reachable"] == blocked.count(False)
    assert after["posture_search"]["unreachable_episodes"] == [e for e in range(4) if blocked[e]]
    assert "count as unreachable" in (out / "report.md").read_text()
    searches = {
        p.name: p.stat().st_mtime_ns for p in (out / "reachability").glob("*.json") if p.name != "verdicts.json"
    }
    assert (
        len(searches) == 4
    )  # one per scene, shared by the two methods (they pursue the goals differently; the scenes are the same)
    check_reachability(spec, out)  # kept: nothing is searched again
    assert {p.name: p.stat().st_mtime_ns for p in (out / "reachability").glob("*.json")
            if p.name != "verdicts.json"} == searches  # fmt: skip
