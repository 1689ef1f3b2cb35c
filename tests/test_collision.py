"""Collision geometry (softprio.geometry, objectives.collision_clearance): distances against
MuJoCo's mj_geomDistance on the same convex hulls and shapes and against a closed form for
planes, gradients and time derivatives against finite differences, the activation margin's
soundness, and the compiled tick against the reference with collision rows."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from softprio.fast import compile_controller
from softprio.geometry import Shape
from softprio.objectives import CollisionClearance, SelfCollisionClearance
from softprio.objectives.base import safe_activation
from softprio.robot import Robot
from softprio.runs import run_episode
from softprio.scenario import build_episode, load_scenario
from softprio.scene import Scene

SHAPES = {
    "sphere": Shape("sphere", 0.05),
    "box": Shape("box", size=(0.1, 0.2, 0.3), rotation=tuple(map(tuple, pin.rpy.rpyToMatrix(0.3, -0.2, 0.5)))),
    "capsule": Shape("capsule", 0.04, length=0.3, rotation=tuple(map(tuple, pin.rpy.rpyToMatrix(1.0, 0.2, 0.0)))),
    "cylinder": Shape("cylinder", 0.04, length=0.3),
    "plane": Shape("plane", rotation=tuple(map(tuple, pin.rpy.rpyToMatrix(0.2, 0.1, 0.0)))),
}
GEOMS = ["forearm_link_0", "wrist_2_link_0", "ee_link_0"]


@pytest.fixture(scope="module")
def ur5() -> Robot:
    return Robot.from_name("ur5")


def _bound(robot: Robot, fn, centre: np.ndarray) -> Scene:
    scene = Scene({}, {fn.obstacle: (centre, np.array([0.1, -0.2, 0.05]))})
    fn.bind(robot, scene)
    return scene


def _fd_gradient(robot: Robot, fn, scene: Scene, q: np.ndarray, h: float = 1e-6) -> np.ndarray:
    """Central finite differences of g over the joints at q (robot left at q ± h afterwards)."""
    fd, v = np.zeros(q.size), np.zeros(q.size)
    for i in range(q.size):
        dq = np.eye(q.size)[i] * h
        robot.update(q + dq, v)
        up = fn.evaluate(robot, scene).value
        robot.update(q - dq, v)
        fd[i] = (up - fn.evaluate(robot, scene).value) / (2 * h)
    return fd


@pytest.mark.parametrize("shape", list(SHAPES))
def test_gradient_and_time_derivative_match_finite_differences(ur5: Robot, shape: str) -> None:
    rng = np.random.default_rng(1)
    for geom in GEOMS:
        fn = CollisionClearance(geom, shape, SHAPES[shape], name=f"c_{shape}_{geom}")
        scene = _bound(ur5, fn, np.array([0.4, 0.2, 0.3]))
        for _ in range(4):
            q, v, h = rng.uniform(-2, 2, 6), np.zeros(6), 1e-6
            ur5.update(q, v)
            ev = fn.evaluate(ur5, scene)
            fd = _fd_gradient(ur5, fn, scene, q, h)
            np.testing.assert_allclose(ev.gradient, fd, atol=1e-5)  # GJK converges to ~1e-11 m
            # ∂g/∂t: the obstacle translating with its measured velocity for ±h seconds.
            ur5.update(q, v)
            p, vel = scene.obstacles[shape]
            later = Scene({}, {shape: (p + h * vel, vel)})
            earlier = Scene({}, {shape: (p - h * vel, vel)})
            rate = (fn.evaluate(ur5, later).value - fn.evaluate(ur5, earlier).value) / (2 * h)
            np.testing.assert_allclose(ev.rate, rate, atol=1e-5)


def test_self_collision_gradient_matches_finite_differences(ur5: Robot) -> None:
    pairs = ur5.collision.self_pairs()
    assert pairs and all(a != b for a, b in pairs)
    rng = np.random.default_rng(2)
    for a, b in pairs[:4]:
        fn = SelfCollisionClearance(a, b)
        scene = Scene({}, {})
        fn.bind(ur5, scene)
        q = rng.uniform(-2, 2, 6)
        ur5.update(q, np.zeros(6))
        ev = fn.evaluate(ur5, scene)
        np.testing.assert_allclose(ev.gradient, _fd_gradient(ur5, fn, scene, q), atol=1e-5)


def _mujoco_distance(hull: np.ndarray, placement: pin.SE3, shape: Shape, centre: np.ndarray) -> float:
    """mj_geomDistance between a mesh geom of the hull's vertices (MuJoCo collides meshes by
    their convex hull) and the obstacle as a MuJoCo primitive."""
    mujoco = pytest.importorskip("mujoco")
    # World-frame vertices and no geom pose: MuJoCo re-centres a mesh on its inertial frame
    # and moves the geom's frame by the same offset, so the vertices stay where given.
    world = hull @ placement.rotation.T + placement.translation
    verts = " ".join(f"{x:.12g}" for x in world.ravel())
    obs_quat = pin.Quaternion(shape.matrix)
    size = {
        "sphere": f"{shape.radius}",
        "box": " ".join(str(s / 2) for s in shape.size or ()),
        "capsule": f"{shape.radius} {shape.length / 2}",
        "cylinder": f"{shape.radius} {shape.length / 2}",
    }[shape.type]
    xml = f"""<mujoco><asset><mesh name="hull" vertex="{verts}"/></asset><worldbody>
      <geom name="link" type="mesh" mesh="hull"/>
      <geom name="obs" type="{shape.type}" size="{size}" pos="{" ".join(map(str, centre))}"
            quat="{obs_quat.w} {obs_quat.x} {obs_quat.y} {obs_quat.z}"/>
    </worldbody></mujoco>"""
    model = mujoco.MjModel.from_xml_string(xml)
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    return float(mujoco.mj_geomDistance(model, data, 0, 1, 10.0, None))


@pytest.mark.parametrize("shape", ["sphere", "box", "capsule", "cylinder"])
def test_distances_match_mujoco_on_the_same_hulls_and_shapes(ur5: Robot, shape: str) -> None:
    rng = np.random.default_rng(3)
    model = ur5.collision
    for geom in GEOMS[:2]:
        fn = CollisionClearance(geom, shape, SHAPES[shape], name=f"m_{shape}_{geom}")
        for _ in range(3):
            centre = rng.uniform([0.2, -0.4, 0.0], [0.6, 0.4, 0.6])
            scene = _bound(ur5, fn, centre)
            ur5.update(rng.uniform(-2, 2, 6), np.zeros(6))
            d = -fn.evaluate(ur5, scene).value
            gid = model.geometry.getGeometryId(geom)
            hull = np.asarray(model.geometry.geometryObjects[gid].geometry.points())
            placement = model._ensure().oMg[gid]
            assert d == pytest.approx(_mujoco_distance(hull, placement, SHAPES[shape], centre), abs=2e-5)


def test_plane_distance_is_the_lowest_hull_vertex(ur5: Robot) -> None:
    shape = SHAPES["plane"]
    fn = CollisionClearance("forearm_link_0", "plane", shape, name="plane_check")
    centre = np.array([0.1, 0.0, -0.2])
    scene = _bound(ur5, fn, centre)
    model = ur5.collision
    normal = shape.matrix[:, 2]
    for q in np.random.default_rng(4).uniform(-2, 2, (5, 6)):
        ur5.update(q, np.zeros(6))
        d = -fn.evaluate(ur5, scene).value
        gid = model.geometry.getGeometryId("forearm_link_0")
        M = model._ensure().oMg[gid]
        verts = np.asarray(model.geometry.geometryObjects[gid].geometry.points()) @ M.rotation.T + M.translation
        assert d == pytest.approx(float(np.min((verts - centre) @ normal)), abs=1e-7)


def test_an_obstacle_name_has_one_shape(ur5: Robot) -> None:
    ur5.collision.add_obstacle("unique", Shape("sphere", 0.1))
    with pytest.raises(ValueError, match="another shape"):
        ur5.collision.add_obstacle("unique", Shape("sphere", 0.2))


def test_safe_activation_formula() -> None:
    assert safe_activation(4.0, 1.0, 0.01) == pytest.approx(0.26)
    with pytest.raises(ValueError):
        safe_activation(0.0, 1.0, 0.01)


def test_batched_rows_equal_the_functions_one_by_one() -> None:
    ep = build_episode(load_scenario("ur5-cell"))
    scene = ep.world.scene(1.0)
    fast = compile_controller(ep.controller, scene)
    ((model, rows, pairs, used, slot, floors, separation, *_),) = fast._batches
    assert separation.any()  # the forearm's rows
    rows = np.arange(len(fast.external))[rows]
    assert len(rows) == len(fast.external) > 30
    q = np.array(ep.scenario.start.q) + 0.1
    ep.robot.update(q, np.zeros(6))
    centres = {n: scene.obstacles[n][0] for n in used}
    vel = np.array([scene.obstacles[used[k]][1] if k < len(used) else np.zeros(3) for k in slot])
    value, grad, rate, tight = model.evaluate_pairs(pairs, centres, vel, None, separation)
    near = model.evaluate_pairs(pairs, centres, vel, floors, separation)
    assert model._inplace  # results read in place on this build; the Python reads give the same
    model._inplace = False
    try:
        for got, want in zip(model.evaluate_pairs(pairs, centres, vel, floors, separation), near, strict=True):
            np.testing.assert_array_equal(got, want)
    finally:
        model._inplace = True
    for i, row in enumerate(rows):
        fn, con = fast.external[row]
        ev = fn.evaluate(ep.robot, scene)
        assert value[i] == pytest.approx(ev.value, abs=1e-12)
        np.testing.assert_allclose(grad[i], ev.gradient, atol=1e-12)
        assert rate[i] == pytest.approx(ev.rate, abs=1e-12) and tight[i] == pytest.approx(ev.tightening, abs=1e-12)
        # With floors, as the constraint row sees it: exact where the row is in the QP, an
        # over-estimate below the floor with no gradient where it is out.
        row_ev = con.evaluate(ep.robot, scene)
        assert near[0][i] == row_ev.value and near[3][i] == row_ev.tightening
        np.testing.assert_allclose(near[1][i], row_ev.gradient, atol=1e-12)
        inside = con.active(ev.value, ev.tightening)
        assert con.active(near[0][i], near[3][i]) == inside
        if inside:
            assert near[0][i] == pytest.approx(ev.value, abs=1e-12)
            np.testing.assert_allclose(near[1][i], ev.gradient, atol=1e-12)
        else:
            assert ev.value <= near[0][i] and near[0][i] + near[3][i] < floors[i]
            assert not near[1][i].any() and near[2][i] == 0.0


@pytest.mark.parametrize("shape", list(SHAPES))
def test_broad_phase_bounds_every_distance_from_below(ur5: Robot, shape: str) -> None:
    """lower_bounds ≤ coal's distance wherever the bound is positive (where it is used), on
    random postures and obstacle placements; and it is tight enough to skip far pairs."""
    rng = np.random.default_rng(7)
    fns = [CollisionClearance(g, shape, SHAPES[shape], name=f"lb_{shape}_{g}") for g in ur5.collision.robot_geometries]
    scene = Scene({}, {shape: (np.zeros(3), np.zeros(3))})
    for fn in fns:
        fn.bind(ur5, scene)
    pairs = np.array([fn._pair for fn in fns])
    model, used = ur5.collision, 0
    for _ in range(60):
        ur5.update(rng.uniform(-3, 3, 6), np.zeros(6))
        centre = {shape: rng.uniform(-0.9, 0.9, 3)}
        bound = model.lower_bounds(pairs, centre)
        exact = np.array([model.distance(p)[0] for p in pairs])
        positive = bound > 0
        assert (bound[positive] <= exact[positive] + 1e-9).all()
        used += int(positive.sum())
    assert used > (0 if shape == "plane" else 60)


def test_self_pair_bounds_are_below_the_distance(ur5: Robot) -> None:
    fns = [SelfCollisionClearance(a, b) for a, b in ur5.collision.self_pairs()]
    for fn in fns:
        fn.bind(ur5, Scene({}, {}))
    pairs, model = np.array([fn._pair for fn in fns]), ur5.collision
    rng = np.random.default_rng(8)
    for _ in range(40):
        ur5.update(rng.uniform(-3, 3, 6), np.zeros(6))
        bound = model.lower_bounds(pairs, {})
        exact = np.array([model.distance(p)[0] for p in pairs])
        assert (bound[bound > 0] <= exact[bound > 0] + 1e-9).all()


def test_compiled_matches_reference_in_the_cell() -> None:
    """Shelves (boxes), a sweeping cylinder, the table (plane) and self-collision pairs, with
    rows entering and leaving through their activation margin, on both paths."""
    sc = load_scenario("ur5-cell", ["control.duration=3"])
    ep = build_episode(sc)
    ep.controller.bind(ep.world.scene(0.0))
    fast = compile_controller(build_episode(sc).controller, ep.world.scene(0.0))
    changed = 0
    last = None
    for k in range(round(sc.control.duration / sc.control.dt)):
        q, v, scene = ep.plant.q.copy(), ep.plant.v.copy(), ep.world.scene(k * sc.control.dt)
        a, b = ep.controller.tick(q, v, scene), fast.tick(q, v, scene)
        np.testing.assert_allclose(b.alpha, a.alpha, atol=1e-9)
        np.testing.assert_allclose(b.command, a.command, atol=1e-9 * (1 + np.abs(a.command).max()))
        active = fast.ext[:, 2].copy()
        changed += last is not None and bool((active != last).any())
        last = active
        ep.plant.step(a.command)
    assert 0 < last.sum() < last.size and changed > 0  # some rows in, some out, and the set moved


def test_compiled_cell_rows_with_a_far_or_unmeasured_obstacle_match_the_reference() -> None:
    """The collision batch's compiled gather: a cylinder measured beyond FAR (parked, 20 km away)
    hands its batch to the per-function path, a NaN measurement makes both paths keep the last
    finite scene; on each tick the compiled rows, weights and command are the reference's."""
    from softprio.objectives.collision_clearance import FAR

    sc = load_scenario("ur5-cell", ["control.duration=0.2"])
    ep = build_episode(sc)
    ep.controller.bind(ep.world.scene(0.0))
    fast = compile_controller(build_episode(sc).controller, ep.world.scene(0.0))
    q, v = ep.plant.q.copy(), ep.plant.v.copy()
    for k in range(12):
        scene = ep.world.scene(k * sc.control.dt).copy()
        if k in (3, 4):
            scene.obstacles["forearm"] = (np.array([2.0 * FAR, 0.0, 0.0]), np.zeros(3))
        if k in (7, 8):
            scene.obstacles["forearm"] = (np.array([np.nan, 0.0, 0.0]), np.zeros(3))
        a, b = ep.controller.tick(q, v, scene), fast.tick(q, v, scene)
        np.testing.assert_allclose(b.alpha, a.alpha, atol=1e-9)
        np.testing.assert_allclose(b.command, a.command, atol=1e-9 * (1 + np.abs(a.command).max()))
        np.testing.assert_allclose(b.constraint_values, a.constraint_values, atol=1e-9)
        assert b.scene_fallback == a.scene_fallback == (k in (7, 8))
        ep.plant.step(a.command)
        q, v = ep.plant.q.copy(), ep.plant.v.copy()


def test_left_out_rows_would_not_have_acted() -> None:
    """The activation margin is sound: the cell run with the default margins gives the same
    trajectory as with every row always in the QP."""
    base = run_episode(load_scenario("ur5-cell", ["control.duration=4"]))
    always = [f"constraints.{i}.activation=100.0" for i in range(5)]
    full = run_episode(load_scenario("ur5-cell", ["control.duration=4", *always]))
    np.testing.assert_allclose(base.arrays["q"], full.arrays["q"], atol=1e-9)


@pytest.mark.parametrize(("scene", "tool"), [("ur5-cell", "tool0"), ("panda-cell", "panda_hand_tcp")])
def test_the_cell_keeps_every_mesh_out_where_fixed_weights_collide(scene: str, tool: str) -> None:
    qp = run_episode(load_scenario(scene)).summary
    fixed = run_episode(load_scenario(scene, ["tuner.method=fixed"])).summary
    assert all(c["min_margin_m"] >= -1e-3 for c in qp["constraints"].values())
    assert qp["objectives"][f"distance_{tool}_goal"]["final_error"] < 5e-3
    assert min(c["min_margin_m"] for c in fixed["constraints"].values()) < -0.05


def test_a_failed_deep_penetration_query_is_replaced_and_counted(ur5: Robot, monkeypatch) -> None:
    """coal answers −DBL_MAX when EPA fails on a deep penetration (seen with a link hull
    through the thin cylinder of ur5-cell-torque under fixed weights); the row is replaced by a
    finite centre-line estimate pushing the link out, on both evaluation paths, and counted."""
    import softprio.geometry as geometry

    fn = CollisionClearance("forearm_link_0", "rod", Shape("cylinder", 0.005, length=2.0), name="rod_check")
    scene = Scene({}, {"rod": (np.array([0.3, 0.1, 0.4]), np.zeros(3))})
    fn.bind(ur5, scene)
    ur5.update(np.full(6, 0.3), np.zeros(6))
    real = geometry.pin.computeDistance

    def failing(geom, gdata, k):  # the query runs, then its result reads as EPA's failure
        real(geom, gdata, k)
        gdata.distanceResults[k].min_distance = -1.7976931348623157e308
        return gdata.distanceResults[k]

    real_batch = geometry.pin.computeDistances

    def failing_batch(geom, gdata):  # the batch query (CollisionModel._compute_pairs), likewise
        found = real_batch(geom, gdata)
        for k, active in enumerate(gdata.activeCollisionPairs):
            if active:
                gdata.distanceResults[k].min_distance = -1.7976931348623157e308
        return found

    monkeypatch.setattr(geometry.pin, "computeDistance", failing)
    monkeypatch.setattr(geometry.pin, "computeDistances", failing_batch)
    model = ur5.collision
    before = model.deep_penetrations
    ev = fn.evaluate(ur5, scene)
    assert model.deep_penetrations == before + 1
    assert 0 < ev.value < 1 and np.isfinite(ev.gradient).all() and np.abs(ev.gradient).max() > 0
    value, grad, _, _ = model.evaluate_pairs(np.array([fn._pair]), {"rod": scene.obstacles["rod"][0]}, np.zeros((1, 3)))
    assert value[0] == pytest.approx(ev.value) and np.allclose(grad[0], ev.gradient)
    assert model.deep_penetrations == before + 2
    monkeypatch.setattr(model, "_inplace", False)  # the same through the Python reads
    value, grad, _, _ = model.evaluate_pairs(np.array([fn._pair]), {"rod": scene.obstacles["rod"][0]}, np.zeros((1, 3)))
    assert value[0] == pytest.approx(ev.value) and np.allclose(grad[0], ev.gradient)


def test_separation_time_adds_the_approach_speed_only(ur5: Robot) -> None:
    """tightening = T max(0, nᵀṗ_o): an obstacle closing in needs T·(approach speed) more room,
    one moving away none; value, gradient and rate are those of −d."""
    plain = CollisionClearance("forearm_link_0", "ball", SHAPES["sphere"], name="plain")
    timed = CollisionClearance("forearm_link_0", "ball", SHAPES["sphere"], name="timed", separation_time=0.8)
    centre = np.array([0.35, 0.25, 0.45])
    for fn in (plain, timed):
        fn.bind(ur5, Scene({}, {"ball": (centre, np.zeros(3))}))
    ur5.update(np.array([0.3, -1.2, 1.0, -0.5, 0.4, 0.1]), np.zeros(6))
    plain.evaluate(ur5, Scene({}, {"ball": (centre, np.zeros(3))}))
    n = ur5.collision.distance(plain._pair)[3]  # from the ball to the link
    for speed in (0.3, -0.3):  # towards the link, then away from it
        moving = Scene({}, {"ball": (centre, speed * n)})
        a, b = plain.evaluate(ur5, moving), timed.evaluate(ur5, moving)
        assert a.rate == pytest.approx(speed, abs=1e-9)
        assert a.tightening == 0.0 and b.tightening == pytest.approx(0.8 * max(speed, 0.0), abs=1e-12)
        assert a.value == b.value and a.rate == b.rate  # margins still against the safety distance
        np.testing.assert_array_equal(a.gradient, b.gradient)
    with pytest.raises(ValueError, match="separation_time"):
        CollisionClearance("forearm_link_0", "ball", SHAPES["sphere"], separation_time=-1.0)


def test_run_post_processing_matches_per_pair_queries_on_full_kinematics(ur5: Robot) -> None:
    """mesh_distances (placements-only passes, one batched query per tick) gives what one
    distance query per hull after the tick's full kinematics gives; update_placements leaves
    no gradient that could pass for a real one."""
    from softprio.geometry import Shape
    from softprio.runs.checks import mesh_distances

    sc = load_scenario("paper-static-whole-arm", ["control.duration=0.3"])
    result = run_episode(sc)
    ep = build_episode(sc)
    got = mesh_distances(ep, result.arrays)
    model = ep.robot.collision
    model.add_obstacle("check", Shape("sphere"))
    movable = [o.name for o in model.geometry.geometryObjects[: len(model.robot_geometries)] if o.parentJoint > 0]
    pairs = [model.pair(g, "check", obstacle=True) for g in movable]
    for k in (0, 10, 29):
        ep.robot.update(result.arrays["q"][k], np.zeros(6))
        model.update({"check": result.arrays["obstacles"][k, 0]})
        assert got[k, 0] == pytest.approx(min(model.distance(p)[0] for p in pairs), abs=1e-12)
    position = ep.robot.position.copy()
    ep.robot.update_placements(result.arrays["q"][29])
    np.testing.assert_allclose(ep.robot.position, position, atol=1e-15)
    assert np.isnan(ep.robot.jacobian).all() and np.isnan(ep.robot.drift).all()
