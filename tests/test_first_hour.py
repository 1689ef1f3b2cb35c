"""What a new user meets first: errors that name the field, a typed package, the command on PATH."""

from __future__ import annotations

import re
import subprocess
import sys
from importlib import resources
from pathlib import Path

import numpy as np
import pytest
import yaml

from softprio.errors import ScenarioError
from softprio.scenario import build_episode, load_scenario

ROOT = Path(__file__).resolve().parents[1]
#: paper-static with a pose task (tool down) and a pose objective that names no rotation of its own.
POSE_SCENE = ["tasks=[{type: pose, name: pose, frame: tool0, target: goal, rpy: [3.1416, 0.0, 0.0]}, "
              "{type: damping, name: damping}]",
              "objectives=[{type: pose_distance, frame: tool0, target: goal, weight: 1.0}]",
              "constraints=[]", "control.duration=8.0"]  # fmt: skip


@pytest.mark.parametrize("override, field, says", [
    ("seed=-1", "'seed'", "greater than or equal to 0"),
    ("control.duration=1.0e+9", "'control.duration'", "at most 3600000"),
    ("control.duration=0.005", "'control.duration'", "no tick would run"),
    ("control.dt=0.03", "'control.duration'", "control.dt = 0.03 s does not divide"),
])  # fmt: skip
def test_bad_values_name_their_field(override, field, says):
    with pytest.raises(ScenarioError) as err:
        load_scenario("paper-static", [override])
    assert f"field {field}" in str(err.value) and says in str(err.value)


def test_a_negative_seed_on_the_command_line_names_the_field():
    exe = Path(sys.executable).with_name("softprio")
    proc = subprocess.run([str(exe), "run", "paper-static", "--seed", "-5"], capture_output=True, text=True)
    assert proc.returncode == 2 and "field 'seed'" in proc.stderr and proc.stderr.count("\n") == 1


def test_the_package_is_typed():
    assert resources.files("softprio").joinpath("py.typed").is_file()


def test_make_demo_ends_with_the_line_that_puts_softprio_on_path():
    demo = (ROOT / "Makefile").read_text().split("\ndemo:")[1].split("\n\n")[0]
    assert demo.strip().splitlines()[-1].strip() == '@echo "to run softprio from this shell: source $(VENV)/bin/activate"'


@pytest.mark.parametrize("implementation", ["reference", "compiled"])
@pytest.mark.parametrize("bad, says", [
    ({}, "lacks obstacle 'ball'"),
    ({"ball": (np.zeros(2), np.zeros(3))}, "obstacle 'ball'"),
    ({"ball": ("here", np.zeros(3))}, "obstacle 'ball'"),
])  # fmt: skip
def test_a_measured_scene_missing_or_malformed_names_the_obstacle(implementation, bad, says):
    from softprio.errors import MeasurementError
    from softprio.fast import compile_controller
    from softprio.scene import Scene

    ep = build_episode(load_scenario("paper-static"))
    scene = ep.world.scene(0.0)
    ctrl = ep.controller if implementation == "reference" else compile_controller(ep.controller, scene)
    ctrl.tick(ep.plant.q, ep.plant.v, scene)  # bound to a good scene first, as in a running loop
    broken = Scene(dict(scene.targets), bad)
    with pytest.raises(MeasurementError, match=says):
        ctrl.tick(ep.plant.q, ep.plant.v, broken)


def test_softprio_robot_places_a_frame_as_pinocchio_does():
    import json

    import pinocchio as pin

    from softprio import Robot

    q = [0.0, -1.8, 1.6, -1.4, -1.57, 0.0]
    exe = Path(sys.executable).with_name("softprio")
    proc = subprocess.run([str(exe), "robot", "ur10", "--q", *map(str, q), "--json"], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    info = json.loads(proc.stdout)
    assert info["joints"][0]["name"] == "shoulder_pan_joint" and info["frames"][0] == "tool0"
    model = Robot.from_name("ur10").model
    data = model.createData()
    pin.framesForwardKinematics(model, data, np.array(q))
    expected = data.oMf[model.getFrameId("tool0")].translation
    np.testing.assert_allclose(info["posture"]["position"], expected, atol=1e-12)
    bad = subprocess.run([str(exe), "robot", "ur10", "--q", "0", "--frame", "tool0"], capture_output=True, text=True)
    assert bad.returncode == 2 and "needs 6 joint positions" in bad.stderr and bad.stderr.count("\n") == 1


def test_a_campaign_runs_only_the_methods_asked_for():
    from softprio.campaign import load_campaign
    from softprio.campaign.spec import select_methods

    spec = load_campaign("static-placements")
    picked = select_methods(spec, ["hqp", "qp-improved"])
    assert list(picked.methods) == ["qp-improved", "hqp"] and picked.methods["hqp"] == spec.methods["hqp"]
    assert picked.base == spec.base and picked.vary == spec.vary and picked.episodes == spec.episodes
    with pytest.raises(ScenarioError, match="no method 'qp-fast'"):
        select_methods(spec, ["qp-fast"])
    exe = Path(sys.executable).with_name("softprio")
    proc = subprocess.run([str(exe), "campaign", "static-placements", "--methods", "hqp,nope", "--workers", "0"],
                          capture_output=True, text=True)  # fmt: skip
    assert proc.returncode == 2 and "no method 'nope'" in proc.stderr and proc.stderr.count("\n") == 1


def test_a_collision_clearance_must_say_where_its_safety_distance_is_measured_from():
    row = {"type": "collision_clearance", "obstacle": "ball", "safety_distance": 0.1}
    with pytest.raises(ScenarioError, match=r"measure_from: centre .* or measure_from: surface"):
        load_scenario("paper-static", [f"constraints=[{row}]"])
    sc = load_scenario("paper-static", [f"constraints=[{ {**row, 'measure_from': 'centre'} }]"])
    assert sc.constraints[0].measure_from == "centre"
    for cell in ("ur5-cell", "panda-cell", "ur5-cell-torque"):  # the built-ins say it
        assert {c.measure_from for c in load_scenario(cell).constraints if c.type == "collision_clearance"} == {"surface"}


@pytest.mark.parametrize("motion, says", [
    ("{type: circular, center: [0.5, 0, 0.4], radius: 0.1, rate: 1.0, normal: [0, 0, 0]}", "has no direction"),
    ("{type: linear, position: [0.5, 0, 0.4], velocity: [1.0e+308, 1.0e+308, 0]}", "speed overflows"),
])  # fmt: skip
def test_an_obstacle_motion_no_obstacle_can_have_is_one_named_line(motion, says):
    exe = Path(sys.executable).with_name("softprio")
    proc = subprocess.run([str(exe), "run", "paper-static", "--set", f"world.obstacles.ball.motion={motion}"],
                          capture_output=True, text=True)  # fmt: skip
    assert proc.returncode == 2 and proc.stderr.count("\n") == 1, proc.stderr
    assert "world.obstacles.ball.motion" in proc.stderr and says in proc.stderr


@pytest.mark.parametrize("robot", ["ur10", "xarm7"])
def test_softprio_new_writes_a_starter_scene_that_runs_to_its_goal(robot, tmp_path):
    import json

    exe = Path(sys.executable).with_name("softprio")
    out = tmp_path / "starter.yaml"
    made = subprocess.run([str(exe), "new", robot, "--out", str(out)], capture_output=True, text=True, timeout=300)
    assert made.returncode == 0, made.stderr
    assert out.read_text().startswith("# Written by `softprio new")
    again = subprocess.run([str(exe), "new", robot, "--out", str(out)], capture_output=True, text=True)
    assert again.returncode == 2 and "--force" in again.stderr  # an existing file is not replaced silently
    ran = subprocess.run([str(exe), "run", str(out), "--out", str(tmp_path / "run"), "--no-figures", "--quiet"],
                         capture_output=True, text=True, timeout=300)  # fmt: skip
    assert ran.returncode == 0, ran.stderr
    s = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert next(iter(s["objectives"].values()))["final_error"] <= 0.005
    assert s["min_margin_m"] >= -1e-3 and s["mesh"]["min_margin_m"] >= -1e-3


def test_softprio_new_refuses_a_floating_base_in_one_line():
    exe = Path(sys.executable).with_name("softprio")
    proc = subprocess.run([str(exe), "new", "solo12", "--out", "/nonexistent/x.yaml"], capture_output=True, text=True)
    assert proc.returncode == 2 and "floating base" in proc.stderr and proc.stderr.count("\n") == 1


def test_a_figure_of_a_whole_robot_draws_one_line_per_obstacle_and_keeps_the_legend_off_the_curves(monkeypatch):
    from softprio.runs import figures, run_episode

    figs = []
    monkeypatch.setattr(figures, "save_figure", lambda fig, path: figs.append(fig))
    result = run_episode(load_scenario("talos-static", ["control.duration=0.5"]))
    figures.plot_objectives(result.arrays, result.meta, Path("unused.png"))
    ax = figs[0].axes[0]
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    rows = sum(c["type"] in ("clearance", "collision_clearance") for c in result.meta["constraints"])
    assert rows > 20 and len(labels) <= 9  # 3 objectives, 4 distance lines, 1 safety distance (shared)
    assert any("closest of 17" in s for s in labels)
    figures.plot_alpha(result.arrays, result.meta, Path("unused.png"))
    assert len(result.meta["tasks"]) > 8
    for fig in figs:  # both figures: the legend beside the axes, not over the curves
        fig.canvas.draw()
        ax = fig.axes[0]
        assert ax.get_legend().get_window_extent().x0 >= ax.get_window_extent().x1


def test_a_pose_target_has_one_source_and_a_new_one_mid_run_is_followed_on_both_paths():
    """The README's pose scene: the objective follows the task's rotation; turning the task's
    target mid-run turns the tool there (it stayed at the old yaw when the objective kept its own),
    on the reference and the compiled tick alike."""
    import pinocchio as pin

    from softprio.fast import compile_controller
    from softprio.objectives import PoseDistance

    overrides = POSE_SCENE
    finals = []
    for implementation in ("reference", "compiled"):
        ep = build_episode(load_scenario("paper-static", overrides))
        fn = ep.controller.objectives[0].function
        assert isinstance(fn, PoseDistance) and fn._task is ep.controller.tasks[0]
        scene = ep.world.scene(0.0)
        ctrl = ep.controller if implementation == "reference" else compile_controller(ep.controller, scene)
        for k in range(800):
            if k == 300:
                ep.controller.tasks[0].set_target(rpy=(np.pi, 0.0, np.pi / 2))  # the task only
            out = ctrl.tick(ep.plant.q, ep.plant.v, scene)
            ep.plant.step(out.command)
        np.testing.assert_allclose(fn.target_rotation, pin.rpy.rpyToMatrix(np.pi, 0.0, np.pi / 2))
        R = ep.robot.frame_placement(ep.plant.q, "tool0").rotation
        yaw = pin.rpy.matrixToRpy(R)[2]
        finals.append(ep.plant.q.copy())
        assert abs(abs(yaw) - np.pi / 2) < 0.02, f"{implementation}: yaw {yaw:.3f}"
    np.testing.assert_allclose(finals[0], finals[1], atol=1e-6)
    with pytest.raises(ScenarioError, match="leave out its rpy"):
        build_episode(load_scenario("paper-static", [*overrides[:1], "objectives=[{type: pose_distance, frame: tool0, "
                                                     "target: goal, rpy: [0, 0, 0]}]", "constraints=[]"]))  # fmt: skip


def test_a_pose_task_set_to_an_se3_pose_mid_run_takes_the_tool_there_on_both_paths():
    import pinocchio as pin

    from softprio.fast import compile_controller

    overrides = POSE_SCENE
    finals = []
    for implementation in ("reference", "compiled"):
        ep = build_episode(load_scenario("paper-static", overrides))
        task = ep.controller.tasks[0]
        scene = ep.world.scene(0.0)
        goal = scene.targets["goal"][0] + np.array([-0.05, 0.1, 0.05])
        new = pin.SE3(pin.rpy.rpyToMatrix(np.pi, 0.0, np.pi / 2), goal)
        ctrl = ep.controller if implementation == "reference" else compile_controller(ep.controller, scene)
        for k in range(800):
            if k == 300:
                task.set_target(pose=new)
            out = ctrl.tick(ep.plant.q, ep.plant.v, scene)  # the scene still has the old goal
            ep.plant.step(out.command)
        tool = ep.robot.frame_placement(ep.plant.q, "tool0")
        assert np.linalg.norm(tool.translation - goal) < 0.005, implementation
        assert np.linalg.norm(pin.log3(tool.rotation @ new.rotation.T)) < 0.02, implementation
        assert out.objective_errors[0] < 0.01  # the objective measures against the held pose too
        finals.append(ep.plant.q.copy())
        task.release_target()
        assert ep.controller.held_targets(scene) is scene
    np.testing.assert_allclose(finals[0], finals[1], atol=1e-6)
    with pytest.raises(ValueError, match="3 finite numbers"):
        task.set_target(position=[0.1, np.nan, 0.2])


def test_a_world_motion_that_overflows_is_refused_before_the_run_naming_it():
    from softprio import sim
    from softprio.sim.world import World

    world = World({}, {"ball": sim.Obstacle(sim.LinearMotion([0.5, 0.0, 0.4], [1.0e308, 1.0e308, 0.0]))})
    with pytest.raises(ScenarioError, match=r"world.obstacles.ball: its motion is not finite from t = 0.010 s"):
        world.check_motions(1.0, 0.01)
    World({}, {"ball": sim.Obstacle(sim.LinearMotion([0.5, 0.0, 0.4], [0.1, 0.0, 0.0]))}).check_motions(1.0, 0.01)


def test_a_model_without_collision_geometry_is_one_line_when_meshes_are_protected(tmp_path):
    from test_robot_sources import URDF  # pytest puts tests/ on the path

    bare = tmp_path / "bare.urdf"
    bare.write_text(re.sub(r"<collision>.*?</collision>", "", URDF, flags=re.S))
    exe = Path(sys.executable).with_name("softprio")
    scene = tmp_path / "scene.yaml"
    scene.write_text(yaml.safe_dump({
        "robot": {"urdf": str(bare)}, "start": {"q": [0.3, 0.6, 0.6]},
        "world": {"obstacles": {"ball": {"motion": {"type": "static", "position": [0.5, 0.3, 0.0]}}}},
        "tasks": [{"type": "posture", "name": "rest", "q": [0.3, 0.6, 0.6]}],
        "constraints": [{"type": "collision_clearance", "obstacle": "ball", "measure_from": "centre",
                         "safety_distance": 0.1}],
    }))  # fmt: skip
    proc = subprocess.run([str(exe), "run", str(scene)], capture_output=True, text=True)
    assert proc.returncode == 2 and proc.stderr.count("\n") == 1 and "no collision geometry" in proc.stderr, proc.stderr
