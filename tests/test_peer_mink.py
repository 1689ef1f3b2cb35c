"""The peer method ``mink``: mink's IK on the MuJoCo model of the same URDF, each clearance row a
CollisionAvoidanceLimit whose MuJoCo distance, less its minimum, is the row's margin."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("mink")
pytest.importorskip("mujoco")

from softprio.errors import ScenarioError
from softprio.peers.mink_ik import MinkController
from softprio.runs import run_episode
from softprio.scenario import build_episode, load_scenario


def test_each_collision_limit_measures_its_constraint_margin(rng: np.random.Generator) -> None:
    """MuJoCo's distance over a limit's geom pairs minus its minimum distance equals softprio's
    margin (coal on the same hulls) to MuJoCo's tolerance, at random postures."""
    import mujoco

    ep = build_episode(load_scenario("paper-static-whole-arm"))
    scene = ep.world.scene(0.0)
    peer = MinkController(ep.controller, scene, ep.world)
    robot, model, data = ep.robot, peer._model, peer.configuration.data
    collision = peer.limits[2:-1]
    assert len(collision) == len(ep.controller.constraints)
    for _ in range(5):
        q = ep.plant.q + rng.normal(scale=0.3, size=robot.nv)
        robot.update(q, np.zeros(robot.nv))
        for name, (p, _) in scene.obstacles.items():
            data.mocap_pos[peer._mocap[name]] = p
        qpos = data.qpos.copy()
        qpos[peer._qadr] = q
        peer.configuration.update(qpos)
        for limit, c in zip(collision, ep.controller.constraints, strict=True):
            if not limit.geom_id_pairs:  # mink drops pairs between the world's body and its children
                assert c.function.name in peer.dropped == ["collision_base_link_0_ball"]
                continue
            fromto = np.zeros(6)
            d = min(mujoco.mj_geomDistance(model, data, a, b, 10.0, fromto) for a, b in limit.geom_id_pairs)
            margin = c.margin(c.function.evaluate(robot, scene).value)
            if margin > 0.2:  # beyond the broad phase's bound softprio reports a lower bound
                assert d - limit.minimum_distance_from_collisions >= margin - 1e-6
            else:
                assert d - limit.minimum_distance_from_collisions == pytest.approx(margin, abs=2e-6)
                # Per step Δq the pair may approach by k Δt (d − d_min): softprio's rate k.
                h = limit.compute_qp_inequalities(peer.configuration, ep.controller.dt).h
                assert h.min() == pytest.approx(c.gain * ep.controller.dt * max(margin, 0.0), abs=1e-7)


def test_mink_runs_the_whole_arm_scene_within_the_same_limits() -> None:
    result = run_episode(load_scenario("paper-static-whole-arm", ["tuner.method=mink", "control.duration=4.0"]))
    assert result.meta["implementation"].startswith("mink")
    assert result.arrays["margin_true"].min() > -1e-3
    assert result.arrays["objective_error"][-1, 0] < 0.01
    a_max = build_episode(load_scenario("paper-static-whole-arm")).robot.limits.a_max
    assert (np.abs(result.arrays["command"]) <= a_max + 1e-6).all()  # softprio's acceleration limit for mink


def test_what_mink_cannot_express_is_named() -> None:
    with pytest.raises(ScenarioError, match=r"task 'hand_away' \(RepulsionTask\)"):
        run_episode(load_scenario("panda-static", ["tuner.method=mink", "control.duration=0.1"]))
    with pytest.raises(ScenarioError, match="torque"):
        run_episode(load_scenario("ur5-static-torque", ["tuner.method=mink", "control.duration=0.01"]))
