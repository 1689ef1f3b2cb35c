"""The built-in paper-static scene: QP keeps the clearance, fixed weights break it."""

from __future__ import annotations

import pytest

from softprio.runs import run_episode
from softprio.scenario import load_scenario


def summary(name: str, *overrides: str) -> dict:
    return run_episode(load_scenario(name, list(overrides))).summary


@pytest.fixture(scope="module")
def faithful_qp() -> dict:
    return summary("paper-static", "tuner.method=qp")


@pytest.fixture(scope="module")
def improved_qp() -> dict:
    return summary("paper-static-improved", "tuner.method=qp")


def test_qp_keeps_clearance(faithful_qp: dict) -> None:
    assert faithful_qp["min_margin_m"] >= -1e-3
    assert faithful_qp["qp"]["fallback_ticks"] == 0


def test_fixed_weights_enter_the_safety_sphere() -> None:
    s = summary("paper-static", "tuner.method=fixed")
    assert s["min_margin_m"] < -10e-3
    # ... and settle at a compromise: no convergence (g_o1 ≈ 0.30-0.38 m, as a throwaway prototype of the printed method found).
    assert s["time_to_converge_s"] is None
    assert s["objectives"]["distance_tool0_goal"]["final_error"] > 0.2


@pytest.mark.parametrize("level", ["velocity"])
def test_velocity_level_same_verdict(level: str) -> None:
    assert summary("paper-static", f"control.level={level}")["min_margin_m"] >= -1e-3
    assert summary("paper-static", f"control.level={level}", "tuner.method=fixed")["min_margin_m"] < -10e-3


def test_faithful_weights_are_bang_bang(faithful_qp: dict) -> None:
    """The paper's adaptive Q: α jumps between 0 and 1 (a failure mode we report)."""
    assert faithful_qp["alpha"]["max_step"] > 0.99


def test_improved_settings_converge_and_are_smoother(faithful_qp: dict, improved_qp: dict) -> None:
    assert improved_qp["min_margin_m"] >= -1e-3
    assert improved_qp["time_to_converge_s"] is not None
    assert improved_qp["alpha"]["max_step"] < 0.7
    # Relative smoothing (the default of the improved scenes) lets the weights follow the sign of
    # their cost at any cost magnitude, which the final approach needs (campaign
    # static-placements-whole-arm: 96 % vs 84 % with absolute smoothing), at the price of more α
    # activity: still smoother than the paper's bang-bang weights, and the absolute rule, kept as
    # a named setting, halves the paper's total variation as before.
    assert improved_qp["alpha"]["total_variation"] < faithful_qp["alpha"]["total_variation"]
    absolute = summary("paper-static-improved", "tuner.smoothing_rule=absolute", "tuner.smoothing=0.1")
    assert absolute["alpha"]["total_variation"] < 0.5 * faithful_qp["alpha"]["total_variation"]
    assert absolute["alpha"]["max_step"] < 0.7
    pos = improved_qp["objectives"]["distance_tool0_goal"]["final_error"]
    assert pos < 5e-3


def test_whole_arm_clearance_protects_every_link() -> None:
    """Constraining only the tool lets the wrist capsule 9-10 cm into the safety sphere; hand-
    placed capsules keep their own margins while the wrist_2 mesh goes inside; with the
    collision meshes as constraints every mesh keeps its distance."""
    import numpy as np

    from softprio.objectives import SegmentClearance
    from softprio.robot import Robot
    from softprio.scene import Scene

    whole = summary("paper-static-whole-arm")
    assert len(whole["constraints"]) == 9  # the tool point and the UR5's 8 collision geometries
    assert all(c["min_margin_m"] >= -1e-3 for c in whole["constraints"].values())
    assert whole["mesh"]["min_margin_m"] >= -1e-3
    assert whole["time_to_converge_s"] is not None
    capsules = summary("paper-static-whole-arm-capsules")
    assert all(c["min_margin_m"] >= -1e-3 for c in capsules["constraints"].values())
    assert capsules["mesh"]["min_margin_m"] < -5e-3  # the capsules hold, the wrist_2 mesh does not
    tool_only = run_episode(load_scenario("paper-static-improved")).arrays["q"]
    robot = Robot.from_name("ur5")
    scene = Scene({}, {"ball": (np.array([0.575, -0.2, 0.425]), np.zeros(3))})
    wrist = SegmentClearance("wrist_2_joint", "tool0", "ball", 0.045)
    wrist.bind(robot, scene)
    worst = np.inf
    for q in tool_only[::5]:
        robot.update(q, np.zeros(6))
        worst = min(worst, wrist.error(robot, scene) - 0.1)
    assert worst < -0.05
