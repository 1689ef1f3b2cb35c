"""Scenario presets: a scene that names none gets softprio's improved settings and reaches its goal
on robots no built-in scene uses; ``preset: paper`` is the method as printed; every built-in
scene resolves exactly as it did when the paper's values were the only defaults."""

from __future__ import annotations

import copy

import numpy as np
import pytest

from softprio import Robot
from softprio.errors import ScenarioError
from softprio.runs import run_episode
from softprio.scenario import builtin_names, load_scenario
from softprio.scenario.load import read_raw, validate
from softprio.scenario.schema import PRESETS

#: (robot, tool frame, start posture, a posture whose tool position is the goal) [rad]
ARMS = [
    ("ur10", "tool0", [0.0, -1.8, 1.6, -1.4, -1.57, 0.0], [0.9, -1.2, 1.2, -1.6, -1.57, 0.0]),
    ("xarm7", "link_eef", [0.0, -0.3, 0.0, 0.9, 0.0, 1.2, 0.0], [1.1, 0.1, 0.0, 1.1, 0.0, 1.0, 0.0]),
]


def new_user_scene(robot: str, frame: str, q0: list[float], q1: list[float]) -> dict:
    """What the README's scenario guide leads to: a reachable goal (the tool's position at q1), a
    ball 3 cm above the middle of the straight tool path, the tool point and every collision mesh
    kept 0.1 m from its centre; no tuning setting given."""
    r = Robot.from_name(robot)
    start, goal = (r.frame_placement(np.array(q), frame).translation for q in (q0, q1))
    ball = 0.5 * (start + goal) + [0.0, 0.0, 0.03]
    return {
        "robot": {"name": robot},
        "control": {"duration": 10.0},
        "start": {"q": q0},
        "world": {"targets": {"goal": {"motion": {"type": "static", "position": goal.tolist()}}},
                  "obstacles": {"ball": {"radius": 0.05, "motion": {"type": "static", "position": ball.tolist()}}}},
        "tasks": [{"type": "frame_position", "name": "reach", "frame": frame, "target": "goal"},
                  {"type": "posture", "name": "posture", "q": q0}],
        "objectives": [{"type": "target_distance", "frame": frame, "target": "goal"}],
        "constraints": [{"type": "clearance", "frame": frame, "obstacle": "ball", "safety_distance": 0.1},
                        {"type": "collision_clearance", "links": "all", "obstacle": "ball", "measure_from": "centre",
                         "safety_distance": 0.1}],
    }  # fmt: skip


@pytest.mark.slow
@pytest.mark.parametrize("arm", ARMS, ids=[a[0] for a in ARMS])
def test_an_untuned_scene_on_a_robot_nobody_tuned_reaches_its_goal(arm):
    scene = new_user_scene(*arm)
    s = run_episode(validate(scene)).summary
    error = next(iter(s["objectives"].values()))["final_error"]
    assert error <= 0.005, f"{error * 1000:.1f} mm from the goal"
    assert s["min_margin_m"] >= -1e-3 and s["mesh"]["min_margin_m"] >= -1e-3
    # the paper as printed stalls at the ball's boundary on the same scene
    paper = run_episode(validate({**scene, "preset": "paper"})).summary
    assert next(iter(paper["objectives"].values()))["final_error"] > 0.05


def test_every_built_in_scene_resolves_as_with_the_papers_defaults():
    for name in builtin_names():
        raw, _ = read_raw(name)
        now = load_scenario(name).model_dump()
        paper = validate({**copy.deepcopy(raw), "preset": "paper"}).model_dump()
        now.pop("preset"), paper.pop("preset")
        assert now == paper, name


def test_the_faithful_scenes_name_the_paper_preset():
    for name in ("paper-static", "paper-dynamic-obstacle", "paper-dynamic-target"):
        sc = load_scenario(name)
        assert sc.preset == "paper" and sc.tuner.smoothing_rule == "absolute" and not sc.safety.escape


def test_a_preset_fills_only_what_the_scene_leaves_out():
    scene = new_user_scene(*ARMS[0])
    improved = validate(scene)
    for (block, key), value in PRESETS["improved"].items():
        assert getattr(getattr(improved, block), key) == value
    mine = validate({**scene, "tuner": {"smoothing": 0.5}, "safety": {"recover": False}})
    assert mine.tuner.smoothing == 0.5 and mine.tuner.smoothing_rule == "relative"
    assert mine.safety.recover is False and mine.safety.escape is True
    with pytest.raises(ScenarioError, match="preset"):
        validate({**scene, "preset": "fast"})


def test_a_scene_without_a_posture_task_gets_the_preset_without_the_recovery():
    scene = new_user_scene(*ARMS[0])
    scene["tasks"] = scene["tasks"][:1]
    sc = validate(scene)
    assert sc.safety.escape and sc.tuner.smoothing_rule == "relative" and not sc.safety.recover
