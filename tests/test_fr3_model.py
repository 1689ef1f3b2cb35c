"""softprio's FR3 (``Robot.from_name("fr3")``, franky-sim's URDF) against the MuJoCo model that
franky-sim simulates: the same link placements, limits no wider than the simulator's, and the
posture franky-sim starts at inside them, so a scene planned on softprio's model holds on franky-sim."""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

franky_sim = pytest.importorskip("franky_sim", reason="franky-sim (softprio[robot]) ships the FR3 model")
mujoco = pytest.importorskip("mujoco", reason="the MuJoCo model of franky-sim needs mujoco")

from franky_sim import constants  # noqa: E402
from franky_sim.mujoco_simulator import FrankaMujocoRobot  # noqa: E402

from softprio import Robot, available_robots  # noqa: E402
from softprio.errors import UnknownRobotError  # noqa: E402
from softprio.geometry import Shape  # noqa: E402

ASSETS = Path(franky_sim.__file__).parent / "assets"
JOINTS = [f"fr3_joint{i}" for i in range(1, 8)]
#: Pinocchio frame → franky-sim MuJoCo body with the same placement.
BODIES = {**{f"fr3_link{i}": f"fr3_link{i}" for i in range(8)}, "fr3_hand": "hand", "fr3_link8": "hand"}
#: The TCP franky-sim reports (RobotParameters.ee_tcp_xyz in the hand's frame) [m].
TCP_IN_HAND = np.array([0.0, 0.0, 0.1034])
#: The flange's axes in the hand's: the hand is the flange turned −45° about z (RobotParameters.ee_tcp_rpy).
FLANGE_IN_HAND = np.array(
    [[np.cos(np.pi / 4), -np.sin(np.pi / 4), 0.0], [np.sin(np.pi / 4), np.cos(np.pi / 4), 0.0], [0, 0, 1]]
)


@pytest.fixture(scope="module")
def fr3() -> Robot:
    return Robot.from_name("fr3")


@pytest.fixture(scope="module")
def sim() -> tuple[mujoco.MjModel, mujoco.MjData]:
    spec = mujoco.MjSpec.from_file(str(ASSETS / "fr3.xml"))
    spec.meshdir = str(ASSETS / "meshes")  # as franky-sim builds its scene (its meshdir="assets" is cwd-relative)
    model = spec.compile()
    return model, mujoco.MjData(model)


def _ranges(model: mujoco.MjModel) -> np.ndarray:
    return np.array([model.jnt_range[model.joint(n).id] for n in JOINTS])


def test_the_model_is_the_seven_arm_joints_with_collision_meshes(fr3: Robot) -> None:
    assert "fr3" in available_robots()
    assert fr3.joint_names == JOINTS and fr3.nv == fr3.nq == 7
    assert fr3.locked_joints == pytest.approx(
        dict.fromkeys(("fr3_finger_joint1", "fr3_finger_joint2"), constants.DEFAULT_HAND_INITIAL_WIDTH / 2)
    )
    assert Path(fr3.urdf_path).resolve() == (ASSETS / "fr3.urdf").resolve()
    meshes = [g.meshPath for g in fr3.collision_model.geometryObjects if g.meshPath.endswith("_coll.stl")]
    assert len(meshes) == 9 and fr3.collision_model.ngeoms == 17  # link0-7 and hand; 8 finger boxes
    for name in ("fr3_hand_tcp", "fr3_link8"):
        fr3.frame_id(name)


def test_collision_clearance_on_the_hulls(fr3: Robot) -> None:
    collision = fr3.collision
    collision.add_obstacle("ball", Shape("sphere", 0.05))
    pairs = [collision.pair(g, "ball", obstacle=True) for g in collision.robot_geometries]
    q = np.array(constants.DEFAULT_INITIAL_JOINT_POS)
    fr3.update(q, np.zeros(7))
    hand = fr3.frame_placement(q, "fr3_hand")
    for centre, inside in ((hand.act(np.array([0.0, 0.0, 0.03])), True), (np.array([0.0, 0.0, 2.5]), False)):
        collision.update({"ball": centre})
        d = {g: collision.distance(k)[0] for g, k in zip(collision.robot_geometries, pairs, strict=True)}
        if inside:
            assert d["fr3_hand_0"] < 0 < d["fr3_link0_0"], d
        else:  # 2.5 m above the base: every hull 1.3-2.5 m below the ball's surface
            assert all(1.3 < v < 2.5 for v in d.values()), d


def test_link_placements_match_franky_sims_mujoco_model(fr3: Robot, sim) -> None:
    model, data = sim
    qadr = [model.jnt_qposadr[model.joint(n).id] for n in JOINTS]
    fingers = [model.jnt_qposadr[model.joint(n).id] for n in ("finger_joint1", "finger_joint2")]
    low, high = fr3.limits.q_min, fr3.limits.q_max
    rng = np.random.default_rng(0)
    worst = 0.0
    for q in rng.uniform(low, high, size=(20, 7)):
        data.qpos[:] = 0.0
        data.qpos[qadr] = q
        data.qpos[fingers] = constants.DEFAULT_HAND_INITIAL_WIDTH / 2
        mujoco.mj_kinematics(model, data)
        for frame, body in BODIES.items():
            placement = fr3.frame_placement(q, frame)
            b = model.body(body).id
            worst = max(worst, np.abs(placement.translation - data.xpos[b]).max())
            turn = FLANGE_IN_HAND if frame == "fr3_link8" else np.eye(3)
            np.testing.assert_allclose(placement.rotation, data.xmat[b].reshape(3, 3) @ turn, atol=1e-6, err_msg=frame)
        hand = model.body("hand").id
        tcp = data.xpos[hand] + data.xmat[hand].reshape(3, 3) @ TCP_IN_HAND
        worst = max(worst, np.abs(fr3.frame_placement(q, "fr3_hand_tcp").translation - tcp).max())
        for frame, body in (("fr3_leftfinger", "left_finger"), ("fr3_rightfinger", "right_finger")):
            worst = max(worst, np.abs(fr3.frame_placement(q, frame).translation - data.xpos[model.body(body).id]).max())
    assert worst < 1e-6, f"largest link position difference {worst:.2e} m"


def test_limits_are_the_simulators(fr3: Robot, sim) -> None:
    model, _ = sim
    urdf = {j.get("name"): j.find("limit") for j in ET.parse(ASSETS / "fr3.urdf").iter("joint")}
    urdf_low = np.array([float(urdf[n].get("lower")) for n in JOINTS])
    urdf_high = np.array([float(urdf[n].get("upper")) for n in JOINTS])
    ranges = _ranges(model)
    # Position: franky-sim's MuJoCo ranges (the datasheet's), which lie within the URDF's.
    np.testing.assert_array_equal(fr3.limits.q_min, ranges[:, 0])
    np.testing.assert_array_equal(fr3.limits.q_max, ranges[:, 1])
    assert np.all(urdf_low <= ranges[:, 0]) and np.all(ranges[:, 1] <= urdf_high)
    # Velocity: the URDF's (MuJoCo has none); effort: franky-sim's clamp on commanded torques.
    np.testing.assert_array_equal(fr3.limits.v_max, [float(urdf[n].get("velocity")) for n in JOINTS])
    np.testing.assert_array_equal(fr3.limits.v_max, [2.62, 2.62, 2.62, 2.62, 5.26, 4.18, 5.26])
    np.testing.assert_array_equal(fr3.limits.tau_max, constants.FRANKA_TORQUE_LIMITS_HIGH)
    np.testing.assert_array_equal(-fr3.limits.tau_max, constants.FRANKA_TORQUE_LIMITS_LOW)
    np.testing.assert_array_equal(fr3.limits.a_max, 10.0)


def test_franky_sim_starts_inside_the_limits(fr3: Robot) -> None:
    start = np.array(FrankaMujocoRobot().initial_q)
    np.testing.assert_array_equal(start, constants.DEFAULT_INITIAL_JOINT_POS)
    assert np.all(fr3.limits.q_min < start) and np.all(start < fr3.limits.q_max)


def test_without_franky_sim_the_error_says_what_to_install(monkeypatch: pytest.MonkeyPatch) -> None:
    import importlib.util

    from softprio import robot

    real = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec", lambda name, *a: None if name == "franky_sim" else real(name, *a))
    robot._load_models.cache_clear()
    try:
        with pytest.raises(UnknownRobotError, match=r"pip install 'softprio\[robot\]'"):
            Robot.from_name("fr3")
    finally:
        robot._load_models.cache_clear()
