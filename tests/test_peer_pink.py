"""The peer method ``pink``: Pink's IK on the scenario's tasks, its clearance constraints as
Pink barriers built from softprio's own g and ∂g/∂q (checked by finite differences)."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

pytest.importorskip("pink")

from softprio.errors import ScenarioError
from softprio.peers.common import aligning_rotation
from softprio.peers.pink_ik import PinkController
from softprio.runs import run_episode
from softprio.scenario import build_episode, load_scenario


def test_barriers_are_the_constraint_margins_with_their_gradients(rng: np.random.Generator) -> None:
    ep = build_episode(load_scenario("paper-static-whole-arm"))
    scene = ep.world.scene(0.0)
    peer = PinkController(ep.controller, scene)
    robot = ep.robot
    q0 = ep.plant.q.copy()
    for _ in range(5):
        q = q0 + rng.normal(scale=0.2, size=robot.nv)
        robot.update(q, np.zeros(robot.nv))
        peer._scene[0] = scene
        for barrier, c in zip(peer.barriers, ep.controller.constraints, strict=True):
            barrier.refresh()
            h = barrier.compute_barrier(None)[0]
            assert h == pytest.approx(c.bound - c.inflation - c.function.evaluate(robot, scene).value, abs=1e-12)
            if abs(h) > 0.2:  # far rows carry the broad phase's bound and no gradient
                continue
            J = barrier.compute_jacobian(None)[0]
            fd = np.zeros(robot.nv)
            for j in range(robot.nv):
                e = np.zeros(robot.nv)
                e[j] = 1e-6
                values = []
                for s in (1, -1):
                    robot.update(q + s * e, np.zeros(robot.nv))
                    values.append(barrier.compute_barrier(None)[0])
                fd[j] = (values[0] - values[1]) / 2e-6
            robot.update(q, np.zeros(robot.nv))
            np.testing.assert_allclose(J, fd, atol=1e-5)


def test_aligning_rotation_turns_the_axis_the_shortest_way(rng: np.random.Generator) -> None:
    for _ in range(20):
        R = pin.exp3(rng.normal(size=3))
        d = rng.normal(size=3)
        d /= np.linalg.norm(d)
        axis = int(rng.integers(3))
        T = aligning_rotation(R, axis, d)
        np.testing.assert_allclose(T.T @ T, np.eye(3), atol=1e-12)
        np.testing.assert_allclose(T[:, axis], d, atol=1e-12)
        angle = np.linalg.norm(pin.log3(T @ R.T))
        assert angle == pytest.approx(np.arccos(np.clip(R[:, axis] @ d, -1, 1)), abs=1e-9)


def test_pink_runs_the_whole_arm_scene_within_the_same_limits() -> None:
    result = run_episode(load_scenario("paper-static-whole-arm", ["tuner.method=pink", "control.duration=4.0"]))
    assert result.meta["implementation"].startswith("pink ")
    assert result.summary["method"] == "pink"
    assert result.arrays["margin_true"].min() > -1e-3  # the barriers hold on this scene
    assert result.arrays["objective_error"][-1, 0] < 0.01
    a_max = build_episode(load_scenario("paper-static-whole-arm")).robot.limits.a_max
    assert (np.abs(result.arrays["command"]) <= a_max + 1e-6).all()  # Pink's AccelerationLimit


def test_what_pink_cannot_express_is_named() -> None:
    with pytest.raises(ScenarioError, match=r"task 'hand_away' \(RepulsionTask\)"):
        run_episode(load_scenario("panda-static", ["tuner.method=pink", "control.duration=0.1"]))
    with pytest.raises(ScenarioError, match="torque"):
        run_episode(load_scenario("ur5-static-torque", ["tuner.method=pink", "control.duration=0.01"]))


def test_a_campaign_runs_pink_and_reports_joint_limit_crossings(tmp_path) -> None:
    import pandas as pd

    from softprio.campaign import run_campaign, summarize_campaign
    from softprio.campaign.spec import CampaignSpec

    spec = CampaignSpec.model_validate(
        {"name": "peer-test", "base": "paper-static-whole-arm", "episodes": 2, "seed": 1, "duration": 0.3,
         "vary": {"world.obstacles.ball.motion.position": {"type": "uniform", "low": [0.55, -0.22, 0.40],
                                                           "high": [0.60, -0.18, 0.45]}},
         "methods": {"qp": {"set": ["tuner.method=qp"]}, "pink": {"set": ["tuner.method=pink"]}}}
    )  # fmt: skip
    run_campaign(spec, tmp_path, workers=0, progress=False)
    summary = summarize_campaign(tmp_path)
    assert summary["methods"]["pink"]["completed"] == 2 and summary["methods"]["pink"]["failed"] == 0
    assert summary["methods"]["qp"]["joint_limits"] == {"worst_excursion": 0.0, "episodes_beyond": 0}
    assert "Joint position limits crossed" not in (tmp_path / "report.md").read_text()
    for f in (tmp_path / "episodes" / "pink").glob("*.parquet"):  # as if Pink had crossed a limit by 20 mrad
        rows = pd.read_parquet(f)
        rows["joint_limit_excursion"] = 0.02
        rows.to_parquet(f, index=False)
    summarize_campaign(tmp_path)
    assert "- `pink`: 2/2 episodes, worst 20.0 mrad" in (tmp_path / "report.md").read_text()
