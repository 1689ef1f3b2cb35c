"""Robots with continuous joints (nq ≠ nv): Pinocchio's (cos θ, sin θ) configuration in the
plant, the posture task, the joint limits and the compiled tick; checked against
pin.integrate / pin.difference, finite differences and an angle-wrapping formula."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from softprio.controller import SoftPriorityController
from softprio.errors import MeasurementError, SoftprioError
from softprio.limits import LimitSettings, joint_limit_rows
from softprio.robot import Robot
from softprio.runs import run_episode
from softprio.scenario import build_episode, load_scenario
from softprio.scene import Scene
from softprio.sim.plant import KinematicPlant
from softprio.tasks import PostureTask
from softprio.tuners import QPTuner


@pytest.fixture(scope="module")
def kinova() -> Robot:
    return Robot.from_name("kinova")


def wrap(x: np.ndarray) -> np.ndarray:
    return np.arctan2(np.sin(x), np.cos(x))


def test_configuration_round_trip_and_limits(kinova: Robot, rng: np.random.Generator) -> None:
    assert (kinova.nq, kinova.nv) == (9, 6)
    np.testing.assert_array_equal(kinova.continuous, [0, 3, 5])
    # Continuous joints have no position limit; the others keep the URDF's.
    assert np.isinf(kinova.limits.q_min[[0, 3, 5]]).all() and np.isinf(kinova.limits.q_max[[0, 3, 5]]).all()
    assert np.isfinite(kinova.limits.q_min[[1, 2, 4]]).all()
    np.testing.assert_allclose(kinova.limits.q_min[1], kinova.model.lowerPositionLimit[2])
    for _ in range(20):
        angles = rng.uniform(-6.0, 6.0, 6)
        q = kinova.configuration(angles)
        assert q.shape == (9,)
        np.testing.assert_allclose(np.hypot(q[[0, 4, 7]], q[[1, 5, 8]]), 1.0, atol=1e-15)
        back = kinova.joint_positions(q)
        np.testing.assert_allclose(back[[1, 2, 4]], angles[[1, 2, 4]], atol=1e-15)
        np.testing.assert_allclose(wrap(back[[0, 3, 5]] - angles[[0, 3, 5]]), 0.0, atol=1e-12)
        assert (np.abs(back[[0, 3, 5]]) <= np.pi).all()


def test_integrate_and_offset_agree_with_pinocchio_and_finite_differences(
    kinova: Robot, rng: np.random.Generator
) -> None:
    for _ in range(20):
        q = kinova.configuration(rng.uniform(-3.0, 3.0, 6))
        ref = rng.uniform(-3.0, 3.0, 6)
        dq = rng.normal(size=6)
        np.testing.assert_allclose(kinova.integrate(q, dq), pin.integrate(kinova.model, q, dq), atol=1e-15)
        # q ⊖ q*: plain on bounded joints, wrapped into (−π, π] on continuous ones.
        expected = kinova.joint_positions(q) - ref
        expected[[0, 3, 5]] = wrap(expected[[0, 3, 5]])
        np.testing.assert_allclose(kinova.offset(q, ref), expected, atol=1e-12)
        # d/dε offset(q ⊕ ε v) = v: the tangent the task Jacobian J = S assumes.
        eps = 1e-6
        fd = kinova.offset(kinova.integrate(q, eps * dq), ref) - kinova.offset(kinova.integrate(q, -eps * dq), ref)
        np.testing.assert_allclose(fd / (2 * eps), dq, atol=1e-7)


def test_posture_error_takes_the_short_way_across_the_seam(kinova: Robot) -> None:
    """At θ = −3.0 rad against a reference θ* = 3.0 rad the error is 2π − 6 = 0.283 rad, not −6."""
    task = PostureTask("posture", np.array([3.0, 2.0, 1.0, 0.0, 2.0, 0.0]), kp=10.0, kd=5.0)
    q = kinova.configuration(np.array([-3.0, 2.0, 1.0, 0.0, 2.0, 0.0]))
    kinova.update(q, np.zeros(6))
    err = task.terms(kinova, Scene({}, {})).error
    assert err[0] == pytest.approx(2 * np.pi - 6.0, abs=1e-12)
    np.testing.assert_allclose(err[1:], 0.0, atol=1e-12)
    acc = task.acceleration(kinova, Scene({}, {}))
    assert acc[0] == pytest.approx(-10.0 * (2 * np.pi - 6.0), abs=1e-10)


def test_limit_rows_leave_continuous_joints_free(kinova: Robot) -> None:
    q = kinova.joint_positions(kinova.configuration(np.array([3.1, 3.0, 1.0, -3.1, 2.0, 3.1])))
    _, _, up, names = joint_limit_rows(np.eye(6), q, np.zeros(6), kinova.limits, 0.01, "acceleration",
                                        LimitSettings())  # fmt: skip
    pos = [i for i, n in enumerate(names) if n.startswith("pos")]
    assert np.isinf(np.array(up)[pos][[0, 3, 5]]).all() and np.isfinite(np.array(up)[pos][[1, 2, 4]]).all()
    vel = [i for i, n in enumerate(names) if n.startswith("vel")]
    # Viability on a continuous joint is the velocity limit alone (no braking distance).
    np.testing.assert_allclose(np.array(up)[vel][[0, 3, 5]], kinova.limits.v_max[[0, 3, 5]])


def test_kinematic_plant_stays_on_the_circle(kinova: Robot) -> None:
    angles = np.array([3.0, 2.0, 1.0, 0.0, 2.0, 0.0])
    plant = KinematicPlant(kinova.configuration(angles), np.zeros(6), 0.01, "acceleration", kinova)
    acc = np.array([0.5, 0.0, 0.0, -0.5, 0.0, 0.2])
    for _ in range(300):
        plant.step(acc)
    t = 3.0
    expected = angles + 0.5 * acc * t * t
    got = kinova.joint_positions(plant.q)
    np.testing.assert_allclose(wrap(got - expected), 0.0, atol=1e-9)
    assert got[0] < 0  # went through π
    np.testing.assert_allclose(np.hypot(plant.q[[0, 4, 7]], plant.q[[1, 5, 8]]), 1.0, atol=1e-12)
    with pytest.raises(ValueError, match="needs 9"):
        KinematicPlant(angles, np.zeros(6), 0.01, "acceleration", kinova)


def test_the_kinova_scene_reaches_across_the_seam_where_fixed_weights_stop() -> None:
    """The built-in kinova-reach: the base joint goes from 3.0 rad through π; the QP reaches the
    goal with every collision mesh outside the safety distance, fixed weights stop short; the
    compiled and reference episodes agree."""
    sc = load_scenario("kinova-reach", ["control.duration=4.0"])
    qp = run_episode(sc)
    ref = run_episode(load_scenario("kinova-reach", ["control.duration=4.0", "control.implementation=reference"]))
    fixed = run_episode(load_scenario("kinova-reach", ["control.duration=4.0", "tuner.method=fixed"]))
    assert qp.meta["implementation"] == "compiled" and qp.arrays["q"].shape[1] == 9
    np.testing.assert_allclose(qp.arrays["q"], ref.arrays["q"], atol=1e-8)
    robot = build_episode(sc).robot
    base = np.array([robot.joint_positions(q)[0] for q in qp.arrays["q"]])
    assert base[0] == pytest.approx(3.0) and base[-1] < -2.5  # crossed the seam, not 5.7 rad back round
    assert np.abs(np.diff(np.unwrap(base))).max() < 0.02
    final_qp = qp.arrays["objective_error"][-1, 0]
    assert final_qp < 0.005
    assert fixed.arrays["objective_error"][-1, 0] > 0.1
    assert qp.arrays["margin_true"].min() > -1e-3


def test_bad_joint_states_are_named(kinova: Robot) -> None:
    ctrl = SoftPriorityController(
        kinova, [PostureTask("posture", np.zeros(6), 10.0, 5.0)], [], [], QPTuner(q_rule="fixed"), 0.01
    )
    with pytest.raises(MeasurementError, match=r"needs q \(9,\)"):
        ctrl.tick(np.zeros(6), np.zeros(6), Scene({}, {}))
    q = kinova.configuration(np.zeros(6))
    q[0] = 2.0
    with pytest.raises(MeasurementError, match="unit circle"):
        ctrl.tick(q, np.zeros(6), Scene({}, {}))
    q = kinova.configuration(np.zeros(6))
    q[2] = np.nan
    with pytest.raises(MeasurementError, match="j2s6s200_joint_2"):
        ctrl.tick(q, np.zeros(6), Scene({}, {}))


def test_mujoco_plant_names_the_continuous_joints() -> None:
    with pytest.raises(SoftprioError, match=r"continuous joints.*plant: kinematic"):
        build_episode(load_scenario("kinova-reach", ["plant={type: mujoco, timestep: 0.002}", "control.level=torque"]))


def test_joint_limit_excursion_is_measured_on_joint_positions(kinova: Robot) -> None:
    from softprio.runs.checks import joint_limit_excursion

    inside = kinova.configuration(np.array([3.1, 3.0, 1.0, -3.1, 2.0, 3.1]))
    beyond = kinova.configuration(np.array([3.1, kinova.limits.q_max[1] + 0.05, 1.0, -3.1, 2.0, 3.1]))
    assert joint_limit_excursion(kinova, np.array([inside, inside])) == {"max_excursion": 0.0, "ticks_beyond": 0}
    got = joint_limit_excursion(kinova, np.array([inside, beyond, beyond]))
    assert got["max_excursion"] == pytest.approx(0.05, abs=1e-12) and got["ticks_beyond"] == 2
