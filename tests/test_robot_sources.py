"""Robots the way users have them: URDF text and MuJoCo MJCF files, from Python, YAML and the CLI;
kinematics checked against Pinocchio's URDF file parser and against MuJoCo's own."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from softprio import Robot
from softprio.errors import ScenarioError, SoftprioError
from softprio.runs import run_episode
from softprio.scenario.load import validate

LINK = """
  <link name="l{i}"><inertial><origin xyz="0.15 0 0"/><mass value="1.0"/>
    <inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial>
    <collision><origin xyz="0.15 0 0" rpy="0 1.5708 0"/><geometry><cylinder radius="0.03" length="0.3"/></geometry></collision></link>
  <joint name="j{i}" type="revolute"><parent link="{parent}"/><child link="l{i}"/>
    <origin xyz="{x} 0 0" rpy="{r} 0 0"/><axis xyz="0 0 1"/><limit lower="-2.9" upper="2.9" velocity="3" effort="50"/></joint>"""
URDF = ("<robot name='arm3'><link name='base'/>"
        + "".join(LINK.format(i=i, parent="base" if i == 1 else f"l{i - 1}", x=0.0 if i == 1 else 0.3,
                              r=0.0 if i < 3 else 1.5708) for i in (1, 2, 3))
        + "<link name='tip'/><joint name='tip_j' type='fixed'><parent link='l3'/><child link='tip'/>"
          "<origin xyz='0.3 0 0'/></joint></robot>")  # fmt: skip
MJCF = """<mujoco model="arm3"><worldbody>
  <body name="l1"><joint name="j1" type="hinge" axis="0 0 1" range="-2.9 2.9"/>
    <geom type="capsule" fromto="0 0 0 0.3 0 0" size="0.03" mass="1"/>
    <body name="l2" pos="0.3 0 0"><joint name="j2" type="hinge" axis="0 0 1" range="-2.9 2.9"/>
      <geom type="capsule" fromto="0 0 0 0.3 0 0" size="0.03" mass="1"/>
      <body name="l3" pos="0.3 0 0" euler="90 0 0"><joint name="j3" type="hinge" axis="0 0 1" range="-2.9 2.9"/>
        <geom type="capsule" fromto="0 0 0 0.3 0 0" size="0.03" mass="1"/>
        <body name="tip" pos="0.3 0 0"/></body></body></body></worldbody></mujoco>"""


def test_urdf_text_gives_the_same_robot_as_its_file(tmp_path):
    path = tmp_path / "arm3.urdf"
    path.write_text(URDF)
    a, b = Robot.from_urdf_string(URDF), Robot.from_urdf(path)
    assert a.joint_names == b.joint_names and a.collision_model.ngeoms == b.collision_model.ngeoms == 3
    for q in np.random.default_rng(0).uniform(-2, 2, (10, 3)):
        np.testing.assert_allclose(a.frame_placement(q, "tip").homogeneous, b.frame_placement(q, "tip").homogeneous,
                                   atol=1e-12)  # fmt: skip
    with pytest.raises(SoftprioError, match="not a valid URDF"):
        Robot.from_urdf_string("<robot name='x'><joint/></robot>")


def test_an_mjcf_robot_moves_as_mujoco_moves_it(tmp_path):
    mujoco = pytest.importorskip("mujoco")
    path = tmp_path / "arm3.xml"
    path.write_text(MJCF)
    robot = Robot.from_mjcf(path)
    assert robot.nv == 3 and robot.collision_model.ngeoms == 3
    m = mujoco.MjModel.from_xml_path(str(path))
    d = mujoco.MjData(m)
    tip = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "tip")
    for q in np.random.default_rng(1).uniform(-2, 2, (10, 3)):
        d.qpos[:] = q
        mujoco.mj_kinematics(m, d)
        np.testing.assert_allclose(robot.frame_placement(q, "tip").translation, d.xpos[tip], atol=1e-9)
    with pytest.raises(SoftprioError, match="MJCF file not found"):
        Robot.from_mjcf(tmp_path / "none.xml")


def scene(robot: dict) -> dict:
    return {"robot": robot, "control": {"duration": 1.0}, "start": {"q": [0.3, 0.6, 0.6]},
            "world": {"targets": {"goal": {"motion": {"type": "static", "position": [0.5, 0.3, 0.0]}}}},
            "tasks": [{"type": "frame_position", "name": "reach", "frame": "tip", "target": "goal"}],
            "objectives": [{"type": "target_distance", "frame": "tip", "target": "goal"}]}  # fmt: skip


def test_scenarios_load_robots_from_urdf_text_and_mjcf(tmp_path):
    path = tmp_path / "arm3.xml"
    path.write_text(MJCF)
    for robot in ({"urdf_string": URDF}, {"mjcf": str(path)}):
        s = run_episode(validate(scene(robot))).summary
        assert s["ticks"] == 100 and np.isfinite(s["objectives"]["distance_tip_goal"]["final_error"])
    with pytest.raises(ScenarioError, match="one robot source"):
        validate(scene({"urdf_string": URDF, "mjcf": str(path)}))
    torque = {**scene({"urdf_string": URDF}), "control": {"duration": 1.0, "level": "torque"},
              "plant": {"type": "mujoco"}}  # fmt: skip
    with pytest.raises(SoftprioError, match="not loaded from a URDF file"):
        run_episode(validate(torque))


def test_softprio_robot_reads_a_urdf_or_mjcf_file(tmp_path):
    exe = Path(sys.executable).with_name("softprio")
    (tmp_path / "arm3.urdf").write_text(URDF)
    (tmp_path / "arm3.xml").write_text(MJCF)
    for name in ("arm3.urdf", "arm3.xml"):
        proc = subprocess.run([str(exe), "robot", str(tmp_path / name), "--q", "0.1", "0.2", "0.3", "--frame", "tip"],
                              capture_output=True, text=True)  # fmt: skip
        assert proc.returncode == 0 and "j1" in proc.stdout and "tip at q" in proc.stdout, proc.stderr


def test_a_robot_descriptions_name_loads_from_a_prepared_cache(tmp_path, monkeypatch):
    """robot_descriptions clones a description's repository at first use; there is no network
    here, so the test makes the repository itself (a local git repository holding a URDF where
    z1_description expects it) and points robot_descriptions' table at it: the real clone, into
    a cache folder of the test's, then the real module's paths."""
    pytest.importorskip("robot_descriptions")
    pytest.importorskip("git")
    import importlib

    from git import Repo
    from robot_descriptions import _repositories

    source = tmp_path / "unitree_ros"
    urdf = source / "robots" / "z1_description" / "xacro" / "z1.urdf"
    urdf.parent.mkdir(parents=True)
    urdf.write_text(URDF)
    repo = Repo.init(source)
    repo.index.add([str(urdf.relative_to(source))])
    commit = repo.index.commit("a URDF where z1_description looks for it").hexsha
    monkeypatch.setitem(_repositories.REPOSITORIES, "unitree_ros",
                        _repositories.Repository(cache_path="unitree_ros", commit=commit, url=source.as_uri()))  # fmt: skip
    monkeypatch.setenv("ROBOT_DESCRIPTIONS_CACHE", str(tmp_path / "cache"))
    monkeypatch.delitem(sys.modules, "robot_descriptions.z1_description", raising=False)
    robot = Robot.from_description("z1_description")
    assert robot.joint_names == ["j1", "j2", "j3"]
    assert (tmp_path / "cache" / "unitree_ros" / "robots" / "z1_description" / "xacro" / "z1.urdf").is_file()
    s = run_episode(validate(scene({"description": "z1_description"}))).summary
    assert s["ticks"] == 100
    importlib.invalidate_caches()
    with pytest.raises(SoftprioError, match="has no 'nope_description'"):
        Robot.from_description("nope_description")


def test_a_description_that_cannot_be_fetched_is_one_named_line(tmp_path, monkeypatch):
    pytest.importorskip("robot_descriptions")
    from robot_descriptions import _repositories

    gone = (tmp_path / "nowhere").as_uri()
    monkeypatch.setitem(_repositories.REPOSITORIES, "unitree_ros",
                        _repositories.Repository(cache_path="unitree_ros", commit="0" * 40, url=gone))  # fmt: skip
    monkeypatch.setenv("ROBOT_DESCRIPTIONS_CACHE", str(tmp_path / "cache"))
    monkeypatch.delitem(sys.modules, "robot_descriptions.z1_description", raising=False)
    with pytest.raises(SoftprioError, match=r"could not fetch 'z1_description'.*ROBOT_DESCRIPTIONS_CACHE") as err:
        Robot.from_description("z1_description")
    assert "\n" not in str(err.value)
