"""Bad input gets a clear error naming what is wrong, or a counted fallback — never NaN."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from softprio.errors import (
    MeasurementError,
    ScenarioError,
    StartStateError,
    UnknownFrameError,
    UnknownRobotError,
)
from softprio.robot import Robot
from softprio.runs import run_episode
from softprio.scenario import build_episode, load_scenario


def test_unknown_robot() -> None:
    with pytest.raises(UnknownRobotError, match="'ur55'"):
        Robot.from_name("ur55")
    with pytest.raises(UnknownRobotError, match="URDF file not found"):
        Robot.from_urdf("/no/such/robot.urdf")


def test_unknown_frame(ur5: Robot) -> None:
    with pytest.raises(UnknownFrameError, match="no frame 'tool9'"):
        ur5.track("tool9")
    sc = load_scenario("paper-static", ["tasks.0.frame=tool9"])
    with pytest.raises(UnknownFrameError, match="tool9"):
        run_episode(sc)


def test_unknown_world_object() -> None:
    sc = load_scenario("paper-static", ["constraints.0.obstacle=wall"])
    with pytest.raises(UnknownFrameError, match="no obstacle 'wall'"):
        run_episode(sc)


@pytest.mark.parametrize(
    "text,field",
    [
        (
            "tasks: [{type: frame_position, name: p, frame: tool0, target: goal, kp: fast}]\nstart: {q: [0,0,0,0,0,0]}",
            "tasks.0.frame_position.kp",
        ),
        (
            "tasks: [{type: frame_position, name: p, frame: tool0, target: goal, kpp: 1}]\nstart: {q: [0,0,0,0,0,0]}",
            "tasks.0.frame_position.kpp",
        ),
        ("tasks: [{type: teleport, name: p}]\nstart: {q: [0,0,0,0,0,0]}", "tasks.0"),
        ("tasks: [{type: damping, name: d}]\nstart: {q: [0,0,0,0,0,0]}\ncontrol: {dt: -0.01}", "control.dt"),
        ("tasks: [{type: damping, name: d}]", "start"),
        (
            "tasks: [{type: damping, name: d}]\nstart: {q: [0,0,0,0,0,0]}\nworld: {obstacles: {b: {motion: {type: static, position: [1, 2]}}}}",
            "world.obstacles.b.motion.static.position",
        ),
    ],
    ids=["bad-number", "unknown-key", "unknown-type", "negative-dt", "missing-start", "short-vector"],
)
def test_malformed_scenario_names_the_field(tmp_path: Path, text: str, field: str) -> None:
    path = tmp_path / "bad.yaml"
    path.write_text(text)
    with pytest.raises(ScenarioError, match=f"field '{field}"):
        load_scenario(str(path))


def test_invalid_yaml_and_missing_file(tmp_path: Path) -> None:
    path = tmp_path / "broken.yaml"
    path.write_text("tasks: [unclosed\n")
    with pytest.raises(ScenarioError, match="not valid YAML"):
        load_scenario(str(path))
    with pytest.raises(ScenarioError, match="no built-in scenario or file"):
        load_scenario(str(tmp_path / "missing.yaml"))


def test_wrong_joint_count_names_the_field() -> None:
    with pytest.raises(ScenarioError, match=r"start\.q"):
        build_episode(load_scenario("paper-static", ["start.q=[0, 0, 0]"]))
    with pytest.raises(ScenarioError, match=r"tasks\.2\.q"):
        build_episode(load_scenario("paper-static", ["tasks.2.q=[0, 0]"]))


def test_bad_override() -> None:
    with pytest.raises(ScenarioError, match="expected key=value"):
        load_scenario("paper-static", ["tuner.smoothing"])
    with pytest.raises(ScenarioError, match="not an index"):
        load_scenario("paper-static", ["tasks.7.kp=1"])


def _controller_and_scene():
    ep = build_episode(load_scenario("paper-static"))
    return ep.controller, ep.world.scene(0.0), ep.plant


def test_nan_in_scene_uses_last_valid_and_counts() -> None:
    ctrl, scene, plant = _controller_and_scene()
    ctrl.tick(plant.q, plant.v, scene)
    bad = scene.copy()
    bad.obstacles["ball"] = (np.array([np.nan, 0.0, 0.0]), np.zeros(3))
    out = ctrl.tick(plant.q, plant.v, bad)
    assert out.scene_fallback and ctrl.scene_fallbacks == 1
    assert np.isfinite(out.command).all()
    good = ctrl.tick(plant.q, plant.v, scene)
    np.testing.assert_allclose(out.command, good.command)


def test_nan_in_first_scene_is_an_error() -> None:
    ctrl, scene, plant = _controller_and_scene()
    scene.targets["goal"] = (np.array([np.inf, 0.0, 0.0]), np.zeros(3))
    with pytest.raises(MeasurementError, match="first measured scene"):
        ctrl.tick(plant.q, plant.v, scene)


def test_nan_in_joint_state_is_an_error() -> None:
    ctrl, scene, plant = _controller_and_scene()
    q = plant.q.copy()
    q[3] = np.nan
    with pytest.raises(MeasurementError, match="wrist_1_joint"):
        ctrl.tick(q, plant.v, scene)


def test_infeasible_constraints_use_slack_and_are_counted() -> None:
    # The obstacle rushes at the tool at 3 m/s: no α ∈ [0, 1] can retreat that fast.
    sc = load_scenario(
        "paper-static",
        [
            "world.obstacles.ball.motion={type: linear, position: [0.575, -0.2, 0.425], velocity: [0.0, 3.0, 0.0]}",
            "control.duration=0.5",
        ],
    )
    result = run_episode(sc)
    s = result.summary
    assert s["qp"]["relaxed_ticks"] > 0
    assert s["qp"]["max_slack"] > 0
    assert np.isfinite(result.arrays["command"]).all()
    assert s["qp"]["relaxed_ticks"] == int(np.sum(result.arrays["status"] == 1))


def test_start_inside_safety_sphere() -> None:
    sc = load_scenario(
        "paper-static",
        [
            "world.obstacles.ball.motion={type: static, position: [0.6, 0.0, 0.55]}",
        ],
    )
    with pytest.raises(StartStateError, match="clearance_tool0_ball"):
        run_episode(sc)


def test_constraint_without_bound_names_the_field() -> None:
    with pytest.raises(ScenarioError, match=r"field 'constraints\.0\.target_distance'.*bound is required"):
        load_scenario("paper-static", ["constraints.0={type: target_distance, frame: tool0, target: goal}"])
    with pytest.raises(ScenarioError, match="bound must equal -safety_distance"):
        load_scenario("paper-static", ["constraints.0.bound=-0.2"])


def test_an_axis_objective_that_fights_its_task_is_refused(ur5: Robot) -> None:
    """g = aᵀn is minimised at a = −n (eq. 17): an objective given the task's own direction
    would pull the axis the other way; the controller says which to flip."""
    from softprio import SoftPriorityController, tasks
    from softprio import objectives as g
    from softprio.tuners import QPTuner

    task = tasks.AxisAlignmentTask("orientation", "tool0", "x", [0, 1, 0], kp=25, kd=10)
    same = g.Objective(g.AxisAlignment("tool0", "x", [0, 1, 0]))
    with pytest.raises(ValueError, match=r"'orientation'.*opposite direction"):
        SoftPriorityController(ur5, [task], [same], [], QPTuner(), dt=0.01)
    opposite = g.Objective(g.AxisAlignment("tool0", "x", [0, -1, 0]))
    SoftPriorityController(ur5, [task], [opposite], [], QPTuner(), dt=0.01)  # the paper's convention
    with pytest.raises(ScenarioError, match="opposite direction"):
        build_episode(load_scenario("paper-static", ["objectives.1.direction=[0.0, 1.0, 0.0]"]))


def test_a_target_rotation_is_checked_on_every_assignment() -> None:
    """Orientation and pose targets are live; a non-rotation is refused when assigned, naming
    the attribute, not found in a tick."""
    from softprio import objectives as g
    from softprio import tasks

    pose = tasks.FramePoseTask("pose", "tool0", "goal", np.eye(3), kp=25, kd=10)
    orient = tasks.OrientationTask("orient", "tool0", np.eye(3), kp=25, kd=10)
    objective = g.PoseDistance("tool0", "goal", np.eye(3))
    for owner in (pose, orient, objective):
        with pytest.raises(ValueError, match="target_rotation must be a 3×3 rotation matrix"):
            owner.target_rotation = np.diag([1.0, 1.0, -1.0])  # a reflection
        owner.target_rotation = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    with pytest.raises(ValueError, match="rotation matrix"):
        tasks.FramePoseTask("pose", "tool0", "goal", np.ones((3, 3)), kp=25, kd=10)
