"""UR5 forward kinematics against the published DH parameters (UR CB3 manual)."""

from __future__ import annotations

import numpy as np
import pytest

from softprio.robot import Robot

D = np.array([0.089159, 0.0, 0.0, 0.10915, 0.09465, 0.0823])
A = np.array([0.0, -0.425, -0.39225, 0.0, 0.0, 0.0])
ALPHA = np.array([np.pi / 2, 0.0, 0.0, np.pi / 2, -np.pi / 2, 0.0])
# ROS base_link is the DH base frame rotated by π about z.
BASE = np.diag([-1.0, -1.0, 1.0])


def dh_chain(q: np.ndarray, n: int = 6) -> np.ndarray:
    """4×4 pose of DH frame n in the DH base frame (n = 6: the flange)."""
    T = np.eye(4)
    for i in range(n):
        ct, st = np.cos(q[i]), np.sin(q[i])
        ca, sa = np.cos(ALPHA[i]), np.sin(ALPHA[i])
        T = T @ np.array(
            [
                [ct, -st * ca, st * sa, A[i] * ct],
                [st, ct * ca, -ct * sa, A[i] * st],
                [0.0, sa, ca, D[i]],
                [0.0, 0.0, 0.0, 1.0],
            ]
        )
    return T


CONFIGS = [
    np.zeros(6),
    np.array([-2.8, -2.0, -1.15, 0.0, 0.0, 0.0]),
    np.array([-2.989, -1.585, -2.775, -0.017, -1.637, 1.496]),
    np.array([0.3, -0.7, 1.2, -2.0, 0.9, 2.5]),
    np.array([1.5, 0.4, -2.9, 3.0, -1.2, -0.4]),
]


@pytest.mark.parametrize("q", CONFIGS, ids=[f"q{i}" for i in range(len(CONFIGS))])
def test_tool0_matches_dh(ur5: Robot, q: np.ndarray) -> None:
    placement = ur5.frame_placement(q, "tool0")
    T = dh_chain(q)
    np.testing.assert_allclose(placement.translation, BASE @ T[:3, 3], atol=1e-9)
    np.testing.assert_allclose(placement.rotation, BASE @ T[:3, :3], atol=1e-9)


def test_update_gives_same_placement_as_separate_pass(ur5: Robot, rng: np.random.Generator) -> None:
    k = ur5.track("tool0")
    q = rng.uniform(-3, 3, 6)
    ur5.update(q, rng.normal(size=6))
    ref = ur5.frame_placement(q, "tool0")
    np.testing.assert_allclose(ur5.position[k], ref.translation, atol=1e-12)
    np.testing.assert_allclose(ur5.rotation[k], ref.rotation, atol=1e-12)


def test_joint_origin_is_a_frame(ur5: Robot) -> None:
    """Joint 4's origin (the paper's dynamic-obstacle point) lies on the DH axis z3 at a
    constant offset along it, whatever the configuration."""

    def offset(q: np.ndarray) -> np.ndarray:
        T = dh_chain(q, 3)
        p = ur5.frame_placement(q, "wrist_1_joint").translation
        return (BASE @ T[:3, :3]).T @ (p - BASE @ T[:3, 3])

    q = np.array([0.2, -1.0, 1.3, 0.4, -0.5, 0.6])
    o1, o2 = offset(q), offset(q + np.array([0.3, 0.2, -0.4, 1.0, 1.0, 1.0]))
    np.testing.assert_allclose(o1[:2], 0.0, atol=1e-9)
    np.testing.assert_allclose(o2, o1, atol=1e-9)


def test_limits_from_model(ur5: Robot) -> None:
    np.testing.assert_allclose(ur5.limits.q_max, [2 * np.pi] * 2 + [np.pi] + [2 * np.pi] * 3)
    np.testing.assert_allclose(ur5.limits.v_max, [3.15] * 3 + [3.2] * 3)
    np.testing.assert_allclose(ur5.limits.tau_max, [150.0] * 3 + [28.0] * 3)
    assert np.all(ur5.limits.a_max == 10.0)


def test_joints_by_name(ur5: Robot) -> None:
    from softprio.errors import UnknownFrameError

    assert ur5.joint_names[2] == "elbow_joint" and ur5.joint_index("elbow_joint") == 2
    with pytest.raises(UnknownFrameError, match="no joint 'knee'"):
        ur5.joint_index("knee")


def test_urdf_path_is_recorded_and_reloads(ur5_model: Robot) -> None:
    from pathlib import Path

    path = Path(ur5_model.urdf_path).resolve()
    assert path.is_file() and path.suffix == ".urdf"
    # package://example-robot-data/... resolves against the folder holding example-robot-data/.
    again = Robot.from_urdf(path, path.parents[4])
    assert again.nv == 6
    q = np.array([0.3, -0.7, 1.2, -2.0, 0.9, 2.5])
    np.testing.assert_allclose(
        again.frame_placement(q, "tool0").homogeneous, ur5_model.frame_placement(q, "tool0").homogeneous, atol=1e-12
    )
