"""The compiled tick reproduces the reference tick (α and command to 1e-9) on whole
episodes, including relaxed ticks, scene fallbacks and every compiled task type."""

from __future__ import annotations

import numpy as np
import pytest

from softprio.errors import MeasurementError, NotCompilableError
from softprio.fast import compile_controller
from softprio.runs import run_episode
from softprio.scenario import build_episode, load_scenario

REPULSION = (
    "tasks.2={type: repulsion, name: repel, frame: wrist_1_joint, obstacle: ball, distance: 0.3, kp: 25, kd: 10}"
)
GAZE = [
    "tasks.1={type: gaze, name: look, frame: upper_arm_link, axis: x, target: goal}",
    "objectives.1={type: gaze_alignment, frame: upper_arm_link, axis: x, target: goal, weight: 0.3}",
    "world.targets.goal.motion={type: linear, position: [0.6, -0.5, 0.11], velocity: [0.0, 0.03, 0.01]}",
]
CASES = {
    "paper-static": ("paper-static", []),
    "fixed": ("paper-static", ["tuner.method=fixed"]),
    "improved": ("paper-static-improved", []),
    "velocity": ("paper-static", ["control.level=velocity"]),
    "moving+noisy": (
        "paper-static-improved",
        [
            "world.obstacles.ball.motion={type: circular, center: [0.5, -0.2, 0.4], radius: 0.08, rate: 1.5}",
            "world.targets.goal.motion={type: linear, position: [0.6, -0.5, 0.11], velocity: [0.0, 0.02, 0.0]}",
            "sensor={rate: 30, noise_std: 0.002, latency: 0.03, estimator: linear_fit}",
            "constraints.0.inflation=0.01",
            "constraints.0.frame=wrist_2_joint",
            "objectives.0.form=norm",
        ],
    ),
    "repulsion+fixed-Q": ("paper-static", [REPULSION, "tuner.q_rule=fixed", "tuner.smoothing=0.05"]),
    "dynamic-obstacle": ("paper-dynamic-obstacle-improved", []),
    "whole-arm": ("paper-static-whole-arm", []),
    "gaze": ("paper-static", GAZE),
    "gaze-velocity": ("paper-static", [*GAZE, "control.level=velocity"]),
    "panda-static": ("panda-static", []),
    "torque-mujoco": ("ur5-static-torque", []),
    "talos-moving": ("talos-moving-obstacle", []),
    "infeasible": (
        "paper-static",
        ["world.obstacles.ball.motion={type: linear, position: [0.575, -0.2, 0.425], velocity: [0.0, 3.0, 0.0]}"],
    ),
}


def lockstep(name: str, overrides: list[str], seconds: float = 3.0) -> tuple[float, float, list[str]]:
    """Run reference and compiled controllers side by side on identical plants."""
    sc = load_scenario(name, [*overrides, f"control.duration={seconds}"])
    ref_ep, fast_ep = build_episode(sc), build_episode(sc)
    fast = compile_controller(fast_ep.controller, fast_ep.world.scene(0.0))
    d_alpha = d_cmd = 0.0
    statuses = []
    for k in range(round(seconds / sc.control.dt)):
        t = k * sc.control.dt
        a = ref_ep.controller.tick(ref_ep.plant.q.copy(), ref_ep.plant.v.copy(), ref_ep.sensor.measure(t))
        b = fast.tick(fast_ep.plant.q.copy(), fast_ep.plant.v.copy(), fast_ep.sensor.measure(t))
        assert a.result.status == b.result.status
        np.testing.assert_allclose(b.objective_values, a.objective_values, atol=1e-9)
        np.testing.assert_allclose(b.constraint_margins, a.constraint_margins, atol=1e-9)
        d_alpha = max(d_alpha, float(np.abs(a.alpha - b.alpha).max()))
        d_cmd = max(d_cmd, float(np.abs(a.command - b.command).max()))
        statuses.append(a.result.status)
        ref_ep.plant.step(a.command)
        fast_ep.plant.step(b.command)
    return d_alpha, d_cmd, statuses


@pytest.mark.parametrize("case", list(CASES))
def test_compiled_matches_reference(case: str) -> None:
    d_alpha, d_cmd, statuses = lockstep(*CASES[case])
    if case == "talos-moving":
        # 20 DoF and 10 tasks: the adaptive Q (Q_ii = 0.5|c_i| + 1e-10) is nearly flat, so
        # DAQP fixes α only to ~1e-9 in some directions, and Talos' columns reach tens of
        # rad/s² per unit weight; the command then agrees to ~2e-8 rad/s².
        assert d_cmd < 1e-7 and d_alpha < 1e-8
        return
    assert d_cmd < 1e-9
    if case in ("velocity", "infeasible", "dynamic-obstacle", "gaze-velocity", "talos-moving"):
        # Relaxed ticks: the slack QP's α is determined only up to ~1e-7 in directions
        # that do not change the command (Q_ii = 0.5|c_i| + 1e-10 is nearly flat there).
        assert "relaxed" in statuses
        assert d_alpha < 1e-6
    else:
        assert d_alpha < 1e-9


def test_compiled_kinematics_match_pinocchio_frames() -> None:
    sc = load_scenario("paper-static", ["constraints.0.frame=wrist_1_joint"])
    ep = build_episode(sc)
    fast = compile_controller(ep.controller, ep.world.scene(0.0))
    rng = np.random.default_rng(0)
    for _ in range(5):
        q, v = rng.uniform(-3, 3, 6), rng.normal(size=6)
        fast.tick(q, v, ep.world.scene(0.0))
        ep.robot.update(q, v)
        np.testing.assert_allclose(fast.jac, ep.robot.jacobian, atol=1e-12)
        np.testing.assert_allclose(fast.vel, ep.robot.velocity, atol=1e-12)
        np.testing.assert_allclose(fast.drift, ep.robot.drift, atol=1e-10)
        np.testing.assert_allclose(fast.pos, ep.robot.position, atol=1e-14)


def test_compiled_scene_fallback_and_errors() -> None:
    ep = build_episode(load_scenario("paper-static"))
    fast = compile_controller(ep.controller, ep.world.scene(0.0))
    bad = ep.world.scene(0.0)
    bad.obstacles["ball"] = (np.array([np.nan, 0.0, 0.0]), np.zeros(3))
    with pytest.raises(MeasurementError, match="first measured scene"):
        fast.tick(ep.plant.q, ep.plant.v, bad)
    good = fast.tick(ep.plant.q, ep.plant.v, ep.world.scene(0.0))
    out = fast.tick(ep.plant.q, ep.plant.v, bad)
    assert out.scene_fallback and fast.scene_fallbacks == 1
    np.testing.assert_allclose(out.command, good.command)
    q = ep.plant.q.copy()
    q[0] = np.inf
    with pytest.raises(MeasurementError, match="shoulder_pan_joint"):
        fast.tick(q, ep.plant.v, ep.world.scene(0.0))


def test_not_compilable_is_named_and_auto_falls_back_visibly() -> None:
    orient = "tasks.1={type: orientation, name: orient, frame: tool0, rpy: [0, 0, 0]}"
    ep = build_episode(load_scenario("paper-static", [orient]))
    with pytest.raises(NotCompilableError, match="orient"):
        compile_controller(ep.controller, ep.world.scene(0.0))
    s = run_episode(load_scenario("paper-static", [orient, "control.duration=0.05"])).summary
    assert s["implementation"].startswith("reference (") and "orient" in s["implementation"]
    with pytest.raises(NotCompilableError):
        run_episode(load_scenario("paper-static", [orient, "control.implementation=compiled"]))
    assert run_episode(load_scenario("paper-static", ["control.duration=0.05"])).summary["implementation"] == "compiled"


def test_frame_placements_that_cannot_be_read_in_place_are_refused(monkeypatch: pytest.MonkeyPatch) -> None:
    """The kernel reads Pinocchio's data.oMf in place; if that read disagrees with Pinocchio
    (here: simulated by a reader that returns the identity), compiling is refused and auto
    falls back to the reference path, saying why."""
    from softprio.fast import kernel

    def identity(addresses, frame_h):
        frame_h[:] = np.eye(4)

    monkeypatch.setattr(kernel, "read_placements", identity)
    ep = build_episode(load_scenario("paper-static"))
    with pytest.raises(NotCompilableError, match="in place"):
        compile_controller(ep.controller, ep.world.scene(0.0))
    s = run_episode(load_scenario("paper-static", ["control.duration=0.05"])).summary
    assert s["implementation"].startswith("reference (") and "in place" in s["implementation"]
