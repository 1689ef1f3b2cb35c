"""Torque level and the MuJoCo plant, checked against MuJoCo's independent dynamics."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

pytest.importorskip("mujoco")
import mujoco

from softprio.controller import SoftPriorityController
from softprio.errors import ScenarioError, SoftprioError
from softprio.objectives import Clearance, Constraint, Objective, SegmentClearance, TargetDistance
from softprio.robot import Robot
from softprio.runs import run_episode
from softprio.runs.checks import mujoco_clearances
from softprio.scenario import build_episode, load_scenario
from softprio.sim.mujoco_plant import MujocoPlant
from softprio.sim.world import Obstacle, StaticMotion, World
from softprio.tasks import FramePositionTask, JointDampingTask, PostureTask
from softprio.tuners import make_tuner

Q0 = np.array([-2.8, -2.0, -1.15, 0.0, 0.0, 0.0])
BALL = [0.575, -0.2, 0.425]


def _robot(damping: float = 0.0) -> Robot:
    robot = Robot.from_name("ur5")
    robot.set_joint_damping(damping)
    return robot


def _random_states(robot: Robot, rng: np.random.Generator, n: int):
    lim = robot.limits
    for _ in range(n):
        q = rng.uniform(np.maximum(lim.q_min, -3.0), np.minimum(lim.q_max, 3.0))
        yield q, rng.uniform(-1.5, 1.5, robot.nv), rng.uniform(-5.0, 5.0, robot.nv)


def test_inverse_dynamics_reproduces_the_acceleration_in_mujoco(rng):
    """τ = RNEA(q, q̇, q̈*) + D q̇ applied in MuJoCo gives back q̈*.

    MuJoCo's forward dynamics (its own CRBA/RNE on its own URDF import) must return q̈* to
    1e-8 rad/s² (relative to |q̈*| + 1). One simulation step at 0.5 ms must give
    (q̇⁺ − q̇)/h = q̈* to 2 % + 1e-3 rad/s²: the step is implicit in the damping, so it differs
    from the explicit q̈* by about h D M⁻¹ q̈*.
    """
    robot = _robot(damping=0.5)
    world = World({}, {})
    plant = MujocoPlant(robot, Q0, np.zeros(6), 0.0005, world, [], timestep=0.0005)
    worst_fwd, worst_step = 0.0, 0.0
    for q, v, a in _random_states(robot, rng, 30):
        robot.update(q, v)
        tau = robot.inverse_dynamics(a)
        robot.update_dynamics()
        np.testing.assert_allclose(robot.mass_matrix @ a + robot.bias, tau, atol=1e-9)
        if np.any(np.abs(tau) > robot.limits.tau_max):
            continue  # MuJoCo would clamp: not an inverse-dynamics check
        plant.set_state(q, v)
        plant.data.ctrl[plant._act] = tau
        mujoco.mj_forward(plant.model, plant.data)
        qacc = plant.data.qacc[plant.qvel_indices]
        worst_fwd = max(worst_fwd, np.max(np.abs(qacc - a) / (np.abs(a) + 1.0)))
        plant.step(tau)
        step_acc = (plant.v - v) / plant.timestep
        assert np.all(np.abs(step_acc - a) <= 0.02 * np.abs(a) + 1e-3 + 0.02 * np.abs(a).max()), (step_acc, a)
        worst_step = max(worst_step, np.max(np.abs(step_acc - a)))
    assert worst_fwd < 1e-8
    assert worst_step > 0  # the states were really stepped


def test_mujoco_clearance_matches_pinocchio(rng):
    """MuJoCo's margins (distance queries between probe and safety geoms, or site positions)
    equal the controller's on random states: the same geometry through independent code."""
    robot = _robot()
    world = World({}, {"ball": Obstacle(StaticMotion(BALL), 0.05)})
    cons = [
        Constraint(Clearance("tool0", "ball"), -0.1, 4.0, "inequality", 0.0),
        Constraint(SegmentClearance("elbow_joint", "wrist_1_joint", "ball", 0.05), -0.1, 4.0, "inequality", 0.0),
        # Spans the elbow: not fixed to one body, so measured from MuJoCo's sites.
        Constraint(
            SegmentClearance("shoulder_lift_joint", "wrist_1_joint", "ball", 0.05), -0.1, 4.0, "inequality", 0.0
        ),
    ]
    plant = MujocoPlant(robot, Q0, np.zeros(6), 0.002, world, cons, timestep=0.001)
    assert [p is not None for p in plant.clearance_probes] == [True, True, False]  # distance queries, then sites
    scene = world.scene(0.0)
    for c in cons:
        c.function.bind(robot, scene)
    for q, v, _ in _random_states(robot, rng, 10):
        plant.set_state(q, v)
        robot.update(q, v)
        expected = [c.margin(c.function.evaluate(robot, scene).value) for c in cons]
        np.testing.assert_allclose(plant.clearances().margin, expected, atol=1e-12)


def test_contact_with_the_obstacle_is_counted():
    """An obstacle placed on the forearm under zero torque: MuJoCo reports contact."""
    robot = _robot()
    robot.update(Q0, np.zeros(6))
    k = robot.track("wrist_1_joint")
    robot.update(Q0, np.zeros(6))
    world = World({}, {"ball": Obstacle(StaticMotion(robot.position[k] + [0.0, 0.0, 0.06]), 0.05)})
    plant = MujocoPlant(robot, Q0, np.zeros(6), 0.01, world, [], timestep=0.001)
    assert plant.clearances().mesh[0] < 0
    plant.step(np.zeros(6))
    assert plant.period_contacts > 0


def test_torque_rows_bound_the_commanded_torque():
    """With effort limits cut to (5, 40, 20, 2, 2, 2) N·m (gravity alone needs 34 and 16 N·m at
    the shoulder and elbow) and a stiff reaching objective, the torque rows bind on most ticks
    and keep every |τ| within its limit, where the same tick with all weights at 1 would not."""
    robot = _robot()
    tau_max = np.array([5.0, 40.0, 20.0, 2.0, 2.0, 2.0])
    robot.limits = dataclasses.replace(robot.limits, tau_max=tau_max)
    world = World({"goal": StaticMotion([0.6, -0.5, 0.11])}, {})
    tasks = [
        FramePositionTask("position", "tool0", "goal", kp=400.0, kd=40.0),
        PostureTask("posture", Q0, kp=25.0, kd=10.0),
        JointDampingTask("damping", 10.0),
    ]
    objectives = [Objective(TargetDistance("tool0", "goal"), 1.0)]
    ctrl = SoftPriorityController(robot, tasks, objectives, [], make_tuner("fixed"), 0.002, "torque")
    out = ctrl.tick(Q0, np.zeros(6), world.scene(0.0))
    assert np.any(np.abs(out.command) > tau_max)
    # The command is the inverse dynamics of the commanded acceleration.
    robot.update(Q0, np.zeros(6))
    np.testing.assert_allclose(out.command, robot.inverse_dynamics(out.acceleration), atol=1e-10)

    ctrl = SoftPriorityController(robot, tasks, objectives, [], make_tuner("qp"), 0.002, "torque")
    plant = MujocoPlant(robot, Q0, np.zeros(6), 0.002, world, [], timestep=0.001)
    active = []
    for _ in range(300):
        out = ctrl.tick(plant.q, plant.v, world.scene(plant.time))
        assert out.result.status == "optimal"
        assert np.all(np.abs(out.command) <= tau_max + 1e-6)
        active.append(np.any(np.abs(out.command) > tau_max - 1e-6))
        plant.step(out.command)
        np.testing.assert_allclose(plant.applied_torque, out.command)  # MuJoCo did not need to clamp
    assert np.mean(active) > 0.5  # the limit is active, not idle


def test_ur5_static_torque_meets_the_acceptance():
    """The paper's static scene on MuJoCo at torque level: every protected link keeps its
    clearance as MuJoCo measures it (≥ −1 mm), no robot-obstacle contact, |τ| within the
    effort limits at every tick, and the tool converges to 5 mm."""
    result = run_episode(load_scenario("ur5-static-torque"))
    s, a = result.summary, result.arrays
    assert s["physics"]["min_margin_m"] >= -1e-3
    assert set(s["physics"]["constraints"]) == {c["name"] for c in result.meta["constraints"]}
    assert s["physics"]["contact_ticks"] == 0 and s["physics"]["saturated_ticks"] == 0
    assert s["physics"]["min_mesh_clearance_m"]["ball"] > 0
    tau_max = np.array([150, 150, 150, 28, 28, 28.0])
    assert np.all(np.abs(a["command"]) <= tau_max + 1e-9)
    assert s["torque"]["ticks_over_limit"] == 0
    assert s["objectives"]["distance_tool0_goal"]["final_error"] <= 5e-3
    assert s["time_to_converge_s"] is not None
    # MuJoCo's clearance and the controller's agree (same geometry, independent kinematics): to
    # 1e-9 for the tool point; for the link meshes, MuJoCo's GJK on its own convex hull of the
    # same mesh against coal's on softprio's, to 1e-6 m (MuJoCo's convergence tolerance).
    types = [c["type"] for c in result.meta["constraints"]]
    point = np.array([t == "clearance" for t in types])
    # The run measured MuJoCo's clearances on the ticks that could hold a minimum; every tick here.
    recorded = a["mujoco_margin"], a["mesh_clearance"]
    ep = build_episode(load_scenario("ur5-static-torque"))
    ep.controller.bind(ep.world.scene(0.0))
    full = mujoco_clearances(ep, a, every=True)
    for part, every in zip(recorded, full, strict=True):
        measured = np.isfinite(part)
        assert measured.any(axis=0).all() and measured.sum() < 0.5 * part.size
        np.testing.assert_array_equal(part[measured], every[measured])
        np.testing.assert_array_equal(np.nanmin(part, axis=0), every.min(axis=0))
    a = {**a, "mujoco_margin": full[0], "mesh_clearance": full[1]}
    np.testing.assert_allclose(a["mujoco_margin"][:, point], a["margin_true"][:, point], atol=1e-9)
    # Beyond its activation margin a mesh row reports the broad phase's bound (smaller than the
    # true margin, never larger); within it, the exact distance.
    meta = [c for c, p in zip(result.meta["constraints"], point, strict=True) if not p]
    activation = np.array([c["inflation"] + (c["activation"] or np.inf) for c in meta])
    exact = a["margin_true"][:, ~point] <= activation
    assert exact.any(axis=0).sum() >= 6  # base and shoulder stay beyond it
    np.testing.assert_allclose(a["mujoco_margin"][:, ~point][exact], a["margin_true"][:, ~point][exact], atol=1e-6)
    assert (a["margin_true"][:, ~point] <= a["mujoco_margin"][:, ~point] + 1e-6).all()
    assert s["mesh"]["min_margin_m"] >= -1e-3


def test_replayed_clearances_are_those_measured_during_the_run():
    """MujocoPlant.clearances_at on a recorded state gives what clearances() gave at that tick."""
    sc = load_scenario("ur5-static-torque", ["tuner.method=fixed", "control.duration=0.6"])
    ep = build_episode(sc)
    ep.controller.bind(ep.world.scene(0.0))
    plant, seen = ep.plant, []
    for k in range(round(0.6 / sc.control.dt)):
        t = k * sc.control.dt
        out = ep.controller.tick(plant.q, plant.v, ep.sensor.measure(t))
        c = plant.clearances()
        seen.append((plant.q, t, np.concatenate([c.margin, c.mesh])))
        plant.step(out.command)
    q_end = plant.q
    for q, t, expected in seen[::7]:
        c = plant.clearances_at(q, t)
        np.testing.assert_array_equal(np.concatenate([c.margin, c.mesh]), expected)
    plant.end_replay()
    np.testing.assert_array_equal(plant.q, q_end)
    reach, obstacle = plant.clearance_columns()
    assert reach.shape == (len(ep.controller.constraints) + len(ep.world.obstacles), 6) and (reach >= 0).all()
    assert obstacle[-1] == 0 and reach[-1, 0] > 0.5  # every mesh, from the base joint: the whole arm


def test_fixed_weights_hit_the_obstacle_on_mujoco():
    sc = load_scenario("ur5-static-torque", ["tuner.method=fixed", "control.duration=3.0"])
    s = run_episode(sc).summary
    assert s["physics"]["min_margin_m"] < -0.05
    assert s["physics"]["contact_ticks"] > 0


def test_measurement_noise_reaches_the_controller_not_the_record():
    sc = load_scenario("ur5-static-torque", ["plant.q_noise_std=0.001", "control.duration=0.1"])
    ep = build_episode(sc)
    q_seen, _ = ep.plant.measure()
    assert 0 < np.abs(q_seen - ep.plant.q).max() < 0.01
    result = run_episode(sc)
    np.testing.assert_allclose(result.arrays["q"][0], Q0, atol=1e-12)  # the true state is recorded


@pytest.mark.parametrize(
    ("overrides", "field"),
    [
        (["plant.type=kinematic"], "torque needs plant.type mujoco"),
        (["control.level=acceleration"], "mujoco needs control.level torque"),
        (["plant.timestep=0.0007"], "plant.timestep"),
        (["robot.joint_damping=[0.1, 0.2]"], "robot.joint_damping"),
    ],
)
def test_bad_physics_settings_are_named(overrides, field):
    with pytest.raises(ScenarioError, match=field.replace(".", r"\.")):
        build_episode(load_scenario("ur5-static-torque", overrides))


def test_torque_level_refuses_a_model_without_effort_limits():
    robot = _robot()
    robot.limits = dataclasses.replace(robot.limits, tau_max=np.zeros(6))
    with pytest.raises(ValueError, match="effort limits"):
        SoftPriorityController(robot, [JointDampingTask("d", 1.0)], [], [], make_tuner("fixed"), 0.01, "torque")


def test_mujoco_plant_refuses_a_non_finite_torque():
    robot = _robot()
    plant = MujocoPlant(robot, Q0, np.zeros(6), 0.002, World({}, {}), [], timestep=0.001)
    with pytest.raises(SoftprioError, match="finite"):
        plant.step(np.array([0, np.nan, 0, 0, 0, 0.0]))


def test_locked_joints_are_welded_in_mujoco(rng):
    """Panda with its finger joints locked (in Pinocchio by buildReducedModel, in MuJoCo by
    moving the finger bodies to the locked position and deleting the joints and their mimic
    equality): the two models' dynamics agree, τ = RNEA + D q̇ gives back q̈* to 1e-9."""
    robot = Robot.from_name("panda", locked_joints=["panda_finger_joint*"])
    assert set(robot.locked_joints) == {"panda_finger_joint1", "panda_finger_joint2"}
    q0 = np.array([0.0, -0.785398, 0.0, -2.35619, 0.0, 1.5707, 0.785398])
    plant = MujocoPlant(robot, q0, np.zeros(7), 0.002, World({}, {}), [], timestep=0.0005)
    assert plant.model.nq == 7 and plant.model.neq == 0
    for _ in range(10):
        q, v, a = q0 + rng.uniform(-0.4, 0.4, 7), rng.uniform(-1.0, 1.0, 7), rng.uniform(-3.0, 3.0, 7)
        robot.update(q, v)
        plant.set_state(q, v)
        plant.data.ctrl[plant._act] = robot.inverse_dynamics(a)
        mujoco.mj_forward(plant.model, plant.data)
        np.testing.assert_allclose(plant.data.qacc[plant.qvel_indices], a, atol=1e-9)


def test_panda_on_mujoco_at_torque_level():
    qp = run_episode(load_scenario("panda-static-torque")).summary
    assert qp["physics"]["min_margin_m"] >= -1e-3 and qp["physics"]["contact_ticks"] == 0
    assert qp["torque"]["ticks_over_limit"] == 0 and qp["physics"]["saturated_ticks"] == 0
    assert qp["objectives"]["distance_panda_hand_tcp_goal"]["final_error"] < 0.02
    fixed = run_episode(load_scenario("panda-static-torque", ["tuner.method=fixed", "control.duration=4"])).summary
    assert fixed["physics"]["min_margin_m"] < -0.02


def test_a_locked_floating_base_is_refused_on_mujoco():
    robot = Robot.from_name("talos", locked_joints=["root_joint", "leg_*"])
    with pytest.raises(SoftprioError, match="floating base"):
        MujocoPlant(robot, robot.q.copy(), np.zeros(robot.nv), 0.002, World({}, {}), [], timestep=0.001)


def test_the_cell_on_mujoco_keeps_every_mesh_out_and_fixed_weights_collide():
    """ur5-cell-torque: the shelves, table and sweeping cylinder are MuJoCo geoms; MuJoCo measures
    every collision row on its own hulls of the meshes."""
    qp = run_episode(load_scenario("ur5-cell-torque")).summary
    assert qp["physics"]["min_margin_m"] >= -1e-3 and qp["physics"]["contact_ticks"] == 0
    assert len(qp["physics"]["constraints"]) == len(qp["constraints"]) > 30
    assert qp["torque"]["ticks_over_limit"] == 0
    assert qp["objectives"]["distance_tool0_goal"]["final_error"] < 5e-3
    fixed = run_episode(load_scenario("ur5-cell-torque", ["tuner.method=fixed"])).summary
    assert fixed["physics"]["contact_ticks"] > 0 and fixed["physics"]["min_margin_m"] < -0.05


def _two_plants(world_factory):
    robot = _robot(0.2)
    return [MujocoPlant(robot, Q0, np.zeros(6), 0.004, world_factory(), [], timestep=0.001) for _ in range(2)]


def test_the_compiled_period_is_the_python_loop_bit_for_bit():
    """The compiled step (softprio.sim.mujoco_native) against the bindings' loop, substep by
    substep: a ball swept through the forearm while the arm is pushed, so that contacts and the
    moving mocap body are exercised; states, clock, contacts and applied torques agree exactly."""
    from softprio.sim.world import LinearMotion

    robot = _robot()
    robot.update(Q0, np.zeros(6))
    k = robot.track("wrist_1_joint")
    robot.update(Q0, np.zeros(6))
    start = robot.position[k] + [0.0, -0.3, 0.06]

    def world():
        return World({}, {"ball": Obstacle(LinearMotion(start, np.array([0.0, 1.0, 0.0])), 0.05)})

    compiled, reference = _two_plants(world)
    assert compiled.stepping == "compiled"
    rng = np.random.default_rng(3)
    contacts = 0
    for _ in range(150):
        tau = rng.uniform(-20.0, 20.0, 6)
        compiled.step(tau)
        reference.step_reference(tau)
        for name in ("qpos", "qvel", "xpos", "mocap_pos", "actuator_force"):
            np.testing.assert_array_equal(getattr(compiled.data, name), getattr(reference.data, name), err_msg=name)
        assert compiled.time == reference.time
        assert compiled.period_contacts == reference.period_contacts
        np.testing.assert_array_equal(compiled.applied_torque, reference.applied_torque)
        contacts += compiled.period_contacts
    assert contacts > 0  # the sweep did touch the arm


def test_the_compiled_period_refuses_a_non_finite_torque_without_stepping():
    compiled, _ = _two_plants(lambda: World({}, {}))
    before = compiled.data.qpos.copy(), compiled.time
    with pytest.raises(SoftprioError, match="finite"):
        compiled.step(np.array([0.0, 0.0, np.inf, 0.0, 0.0, 0.0]))
    np.testing.assert_array_equal(compiled.data.qpos, before[0])
    assert compiled.time == before[1]


def test_the_plant_says_how_it_steps_and_falls_back_when_the_check_fails(monkeypatch):
    """Without MuJoCo's C addresses (or when the self-test disagrees) the plant steps through
    the bindings and says why, in `stepping` and in the run's meta."""
    from softprio.sim import mujoco_native

    functions, how = mujoco_native.load()
    assert how == "compiled"
    monkeypatch.setattr(mujoco_native, "load", lambda: (None, "python (test: no compiled step)"))
    plant = _two_plants(lambda: World({}, {}))[0]
    assert plant.stepping == "python (test: no compiled step)"
    plant.step(np.zeros(6))
    assert plant.time == pytest.approx(0.004)
    monkeypatch.setattr(mujoco_native, "step_period", lambda *args: 0)  # a "compiled step" that does nothing
    assert "differs" in mujoco_native._self_test(mujoco, functions)
    result = run_episode(load_scenario("ur5-static-torque", ["control.duration=0.01"]), checks=True)
    assert result.meta["plant"]["stepping"] == "python (test: no compiled step)"
