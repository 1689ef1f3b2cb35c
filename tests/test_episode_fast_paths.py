"""The streamlined episode loop and post-run checks against their state-by-state references:
batched margins between ticks, world trajectories at once, the compiled kinematic plant, and
the mesh closest approach from a fraction of the ticks (a Lipschitz bound checked on its own)."""

from __future__ import annotations

import numpy as np
import pytest

from softprio.runs import run_episode
from softprio.runs.checks import (
    _mesh_queries,
    closest_mesh_distances,
    margins_between_ticks,
    margins_between_ticks_reference,
    mesh_distances,
)
from softprio.runs.mesh_check import joint_reach
from softprio.scenario import build_episode, load_scenario
from softprio.sim import CircularMotion, LinearMotion, RandomWaypointMotion, StaticMotion
from softprio.sim.plant import KinematicPlant

SCENES = [
    ("paper-static-improved", ["control.duration=2.0"]),  # a point clearance: batched
    ("paper-dynamic-obstacle", ["control.duration=2.0"]),  # velocity level, moving obstacle
    ("panda-static", ["control.duration=2.0"]),  # capsules and collision rows: mixed
    ("kinova-reach", ["control.duration=2.0"]),  # continuous joints (nq ≠ nv)
]


@pytest.fixture(scope="module", params=SCENES, ids=[s for s, _ in SCENES])
def run(request):
    name, overrides = request.param
    scenario = load_scenario(name, overrides)
    result = run_episode(scenario)
    ep = build_episode(scenario)
    ep.controller.bind(ep.world.scene(0.0))
    return result, ep


def test_margins_between_ticks_match_the_state_by_state_reference(run) -> None:
    result, ep = run
    reference = margins_between_ticks_reference(ep, result.arrays)
    every = margins_between_ticks(ep, result.arrays, every=True)
    np.testing.assert_allclose(every, reference, rtol=0, atol=1e-12)
    # From the bound: exact wherever evaluated, the same column minima, far fewer states.
    fast = margins_between_ticks(ep, result.arrays)
    evaluated = ~np.isnan(fast)
    assert (evaluated.all(axis=1) == evaluated.any(axis=1)).all()  # a state has all its columns or none
    np.testing.assert_array_equal(fast[evaluated], every[evaluated])
    np.testing.assert_array_equal(np.nanmin(fast, axis=0), every.min(axis=0))
    np.testing.assert_array_equal(fast, result.arrays["margin_between_ticks"], strict=False)
    if ep.scenario.name == "paper-static-improved":  # one point far from the ball most of the time
        assert evaluated[:, 0].sum() < 0.3 * len(fast)


def test_halfway_bound_holds_at_every_state(run) -> None:
    """m(t + Δt/2) ≥ m(t) − Σρ|Δθ| − ‖Δp_obstacle‖ (the bound that decides which halfway
    states are evaluated), on every recorded tick against the exact halfway margins."""
    result, ep = run
    from softprio.runs.checks import _halfway_lower_bounds, _midpoints

    low = _halfway_lower_bounds(ep, result.arrays, *_midpoints(ep, result.arrays))
    assert low is not None
    every = margins_between_ticks(ep, result.arrays, every=True)
    assert (every >= low - 1e-12).all()
    assert (every - low).min() < 1e-3  # and it is tight somewhere (sub-millimetre)


def test_recorded_obstacles_and_targets_are_the_world_at_each_tick(run) -> None:
    result, ep = run
    a = result.arrays
    for k in range(0, len(a["t"]), 37):
        scene = ep.world.scene(float(a["t"][k]))
        np.testing.assert_array_equal(a["obstacles"][k], np.array([p for p, _ in scene.obstacles.values()]))
        np.testing.assert_array_equal(a["targets"][k], np.array([p for p, _ in scene.targets.values()]))


def test_closest_mesh_distance_is_exact_from_fewer_queries(run) -> None:
    result, ep = run
    full = mesh_distances(ep, result.arrays)
    assert full is not None  # every scene here has collision meshes and an obstacle
    fast = closest_mesh_distances(ep, result.arrays)
    queried = ~np.isnan(fast)
    np.testing.assert_array_equal(np.nanmin(fast, axis=0), full.min(axis=0))
    np.testing.assert_array_equal(fast[queried], full[queried])
    assert queried.all(axis=1).sum() == queried.any(axis=1).sum()  # a queried tick has every obstacle
    assert result.summary["mesh"]["min_distance_to_centre_m"] == {
        n: float(full[:, k].min()) for k, n in enumerate(ep.world.obstacles)
    }
    if ep.scenario.name == "paper-static-improved":
        assert queried[:, 0].sum() < 0.3 * len(full)


def test_joint_reach_bounds_how_far_the_meshes_move(run) -> None:
    """|d(q_b) − d(q_a)| ≤ Σ ρ_i |θ_b − θ_a| for random configuration pairs and a fixed point,
    with d computed exactly on the hulls (the bound closest_approach prunes with)."""
    _, ep = run
    setup = _mesh_queries(ep)
    assert setup is not None
    model, groups, keys, movable = setup
    reach = joint_reach(model, movable)
    assert reach is not None and (reach >= 0).all()
    robot, rng = ep.robot, np.random.default_rng(4)
    point = {keys[0]: ep.world.scene(0.0).obstacles[next(iter(ep.world.obstacles))][0]}
    lo, hi = np.maximum(robot.limits.q_min, -np.pi), np.minimum(robot.limits.q_max, np.pi)
    tightest = 0.0
    for _ in range(60):
        a = rng.uniform(lo, hi)
        b = a + rng.normal(0.0, 0.2, a.size) * (rng.random(a.size) < 0.5)
        d = []
        for theta in (a, b):
            robot.update_placements(robot.configuration(theta), frames=False)
            d.append(model.min_distances(groups[:1], point)[0])
        bound = float(np.abs(b - a) @ reach)
        assert abs(d[1] - d[0]) <= bound + 1e-9
        tightest = max(tightest, abs(d[1] - d[0]) / max(bound, 1e-12))
    assert tightest > 0.05  # the bound is not vacuous: some pairs come within 20× of it


def test_world_trajectories_equal_the_motions_state_by_state() -> None:
    ts = np.arange(0, 2000) * 0.005
    for motion in (
        StaticMotion([0.1, 0.2, 0.3]),
        LinearMotion([0.1, 0.2, 0.3], [0.5, -0.2, 0.1]),
        CircularMotion([0.4, 0.0, 0.3], 0.1, 1.3, normal=[0.2, 0.3, 1.0], phase=0.4),
        RandomWaypointMotion([0.5, 0.0, 0.0], [0.2, -0.3, 0.0], [0.7, 0.3, 0.0], 0.3, seed=3, pause=0.2),
    ):
        expected = np.array([motion.state(float(t))[0] for t in ts])
        np.testing.assert_allclose(motion.positions(ts), expected, rtol=0, atol=1e-15)


@pytest.mark.parametrize("level", ["acceleration", "velocity"])
def test_compiled_plant_step_is_the_numpy_integrator(level: str) -> None:
    rng = np.random.default_rng(1)
    q0, v0, dt = rng.normal(size=6), rng.normal(size=6), 0.001
    plant, q, v = KinematicPlant(q0, v0, dt, level), q0.copy(), v0.copy()
    for _ in range(500):
        u = rng.normal(size=6) * 10.0
        plant.step(u)
        if level == "acceleration":
            q, v = q + (v * dt + 0.5 * u * dt * dt), v + u * dt
        else:
            q, v = q + u * dt, u.copy()
    np.testing.assert_array_equal(plant.q, q)
    np.testing.assert_array_equal(plant.v, v)
    with pytest.raises(ValueError, match="command has shape"):
        plant.step(np.zeros(5))


def test_a_static_world_shares_one_read_only_scene_and_the_compiled_tick_sees_changes() -> None:
    from softprio.fast import compile_controller
    from softprio.sim.world import Obstacle

    ep = build_episode(load_scenario("paper-static-improved", ["control.duration=0.1"]))
    world = ep.world
    first = world.shared_scene(0.0)
    assert first is world.shared_scene(3.0) and first.read_only
    np.testing.assert_array_equal(first.obstacles["ball"][0], world.scene(0.0).obstacles["ball"][0])
    with pytest.raises(ValueError, match="read-only"):
        first.obstacles["ball"][0][0] = 1.0
    with pytest.raises(TypeError):
        first.obstacles["ball"] = (np.zeros(3), np.zeros(3))
    assert not world.scene(0.0).read_only  # World.scene stays a new, mutable scene
    fast = compile_controller(ep.controller, first)
    q, v = ep.plant.q.copy(), ep.plant.v.copy()
    before = fast.tick(q, v, first).constraint_margins.copy()
    np.testing.assert_array_equal(fast.tick(q, v, world.shared_scene(0.1)).constraint_margins, before)
    # Replacing a motion gives a new shared scene, and the tick reads it (no stale buffer).
    moved = np.asarray(world.obstacles["ball"].motion.position) + np.array([0.0, 0.0, 0.05])
    world.obstacles["ball"] = Obstacle(StaticMotion(moved), world.obstacles["ball"].radius)
    second = world.shared_scene(0.2)
    assert second is not first
    np.testing.assert_array_equal(second.obstacles["ball"][0], moved)
    after = fast.tick(q, v, second).constraint_margins
    reference = fast.reference.tick(q, v, world.scene(0.2)).constraint_margins
    np.testing.assert_allclose(after, reference, rtol=0, atol=1e-12)
    assert np.abs(after - before).max() > 1e-3
    # A moving world: a new read-only scene per call, at its own time.
    world.obstacles["ball"] = Obstacle(LinearMotion(moved, [0.0, 0.1, 0.0]), world.obstacles["ball"].radius)
    a, b = world.shared_scene(0.0), world.shared_scene(1.0)
    assert a is not b and a.read_only
    np.testing.assert_allclose(b.obstacles["ball"][0] - a.obstacles["ball"][0], [0.0, 0.1, 0.0], atol=1e-15)
