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
ORIENT = "tasks.1={type: orientation, name: orient, frame: tool0, rpy: [1.2, -0.4, 2.0]}"
GAZE = [
    "tasks.1={type: gaze, name: look, frame: upper_arm_link, axis: x, target: goal}",
    "objectives.1={type: gaze_alignment, frame: upper_arm_link, axis: x, target: goal, weight: 0.3}",
    "world.targets.goal.motion={type: linear, position: [0.6, -0.5, 0.11], velocity: [0.0, 0.03, 0.01]}",
]
PRIORITISED = ["tuner.columns=hierarchy", "tuner.q_rule=priority", "tuner.smoothing=0"]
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
            # Its stall recovery would start at 2.7 s, from states 1e-16 apart on the two paths:
            # SLSQP's witnesses then differ by 1e-9 (a manifold of solutions). The recovery's
            # kernel term is checked on identical states (IDENTICAL["stall-recovery"]).
            "safety.recover=false",
        ],
    ),
    "repulsion+fixed-Q": ("paper-static", [REPULSION, "tuner.q_rule=fixed", "tuner.smoothing=0.05"]),
    "dynamic-obstacle": ("paper-dynamic-obstacle-improved", []),
    "whole-arm": ("paper-static-whole-arm", []),
    "gaze": ("paper-static", GAZE),
    "gaze-velocity": ("paper-static", [*GAZE, "control.level=velocity"]),
    "panda-static": ("panda-static", []),
    # Huber-shaped objectives, wide enough that both enter their fading band within the run.
    "objective-tolerance": ("paper-static-improved", ["objectives.0.tolerance=0.05", "objectives.1.tolerance=0.5"]),
    "torque-mujoco": ("ur5-static-torque", []),
    "orientation": ("paper-static", [ORIENT]),
    # Hierarchy columns and the priority rule (softprio.hierarchy_columns), on the three levels.
    "prioritised": ("paper-static-improved", PRIORITISED),
    "prioritised-velocity": ("paper-static", [*PRIORITISED, "control.level=velocity"]),
    "prioritised-torque": ("ur5-static-torque", PRIORITISED),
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
        # Relative to the command's size: torques reach tens of N·m, accelerations ~10 rad/s².
        d_cmd = max(d_cmd, float(np.abs(a.command - b.command).max() / (1.0 + np.abs(a.command).max())))
        statuses.append(a.result.status)
        ref_ep.plant.step(a.command)
        fast_ep.plant.step(b.command)
    return d_alpha, d_cmd, statuses


@pytest.mark.parametrize("case", list(CASES))
def test_compiled_matches_reference(case: str) -> None:
    d_alpha, d_cmd, statuses = lockstep(*CASES[case])
    # Hierarchy columns: in lockstep the runs drift apart to ~1e-9 within 3 s (nearly singular
    # projected tasks amplify the two kinematics passes' 1e-16 differences).
    assert d_cmd < (1e-8 if case.startswith("prioritised") else 1e-9)
    if case in ("velocity", "infeasible", "dynamic-obstacle", "gaze-velocity", "prioritised-velocity"):
        # Relaxed ticks: the slack QP's α is determined only up to ~1e-7 in directions
        # that do not change the command (Q_ii = 0.5|c_i| + 1e-10 is nearly flat there).
        # Infeasible ticks: relaxed, or (improved scenes, safety.escape on) escape ticks.
        assert "relaxed" in statuses or "escape" in statuses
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
    other = "tuner.solver=quadprog"  # a qpsolvers backend: the compiled tick calls DAQP only
    ep = build_episode(load_scenario("paper-static", [other]))
    with pytest.raises(NotCompilableError, match="quadprog"):
        compile_controller(ep.controller, ep.world.scene(0.0))
    s = run_episode(load_scenario("paper-static", [other, "control.duration=0.05"])).summary
    assert s["implementation"].startswith("reference (") and "quadprog" in s["implementation"]
    with pytest.raises(NotCompilableError):
        run_episode(load_scenario("paper-static", [other, "control.implementation=compiled"]))
    assert run_episode(load_scenario("paper-static", ["control.duration=0.05"])).summary["implementation"] == "compiled"


def test_frame_placements_that_cannot_be_read_in_place_are_refused(monkeypatch: pytest.MonkeyPatch) -> None:
    """The kernel reads Pinocchio's data.oMf in place; if that read disagrees with Pinocchio
    (here: simulated by a reader that returns the identity), compiling is refused and auto
    falls back to the reference path, saying why."""
    from softprio.fast import controller

    def identity(addresses, frame_h):
        frame_h[:] = np.eye(4)

    monkeypatch.setattr(controller, "read_placements", identity)
    ep = build_episode(load_scenario("paper-static"))
    with pytest.raises(NotCompilableError, match="in place"):
        compile_controller(ep.controller, ep.world.scene(0.0))
    s = run_episode(load_scenario("paper-static", ["control.duration=0.05"])).summary
    assert s["implementation"].startswith("reference (") and "in place" in s["implementation"]


def test_compiled_log3_and_jlog3_match_pinocchio(rng: np.random.Generator) -> None:
    """Random rotations, tiny ones and ones within 1e-3…1e-7 rad of a half turn."""
    import pinocchio as pin

    from softprio import so3

    vectors = [rng.normal(size=3) * s for s in (1.0, 2.0, 1e-3, 1e-6, 1e-9) for _ in range(20)]
    for _ in range(20):
        axis = rng.normal(size=3)
        vectors += [axis / np.linalg.norm(axis) * (np.pi - eps) for eps in (1e-3, 1e-5, 1e-7)]
    for w_true in vectors:
        R = pin.exp3(w_true)
        w = np.zeros(3)
        theta = so3.log3(R, w)
        np.testing.assert_allclose(w, pin.log3(R), atol=1e-9)
        assert theta == pytest.approx(np.linalg.norm(pin.log3(R)), abs=1e-9)
        if theta < np.pi - 1e-4:  # Jlog3 grows as 1/(π − θ) at a half turn
            jl = np.zeros((3, 3))
            so3.jlog3(theta, w, jl)
            np.testing.assert_allclose(jl, pin.Jlog3(R), atol=1e-8)


POSE = "tasks.0={type: pose, name: pose, frame: tool0, target: goal, rpy: [-1.4, 0.2, -2.5], kp: 25, kd: 10}"
#: static-placements-whole-arm's episode 49: a constrained local minimum left by the stall
#: recovery at 5.1 s (softprio.recovery), driving to its witness until about 7.4 s.
RECOVERY = ["world.obstacles.ball.motion.position=[0.6096688895339062, -0.3945513550777403, 0.2408890753713901]"]
IDENTICAL = {
    "stall-recovery": ("paper-static-whole-arm", [*RECOVERY, "control.duration=8.0"]),
    "orientation-acceleration": ("paper-static", [ORIENT]),
    "orientation-velocity": ("paper-static", [ORIENT, "control.level=velocity"]),
    "pose-acceleration": ("paper-static", [POSE]),
    "pose-velocity": ("paper-static", [POSE, "control.level=velocity"]),
    "pose-objective": (  # PoseDistance, compiled (its value beside its class)
        "paper-static-improved",
        ["objectives.1={type: pose_distance, frame: tool0, target: goal, rpy: [-1.4, 0.2, -2.5], weight: 0.5}"],
    ),
    "talos-moving": ("talos-moving-obstacle", ["control.duration=3.0"]),
    # Hierarchy columns with orientation, gaze and a posture task of more rows than six.
    "talos-prioritised": ("talos-static", [*PRIORITISED, "control.duration=3.0"]),
    "whole-arm-prioritised": ("paper-static-whole-arm", [*PRIORITISED, "control.duration=4.0"]),
    # With the paper's repulsion task, which takes no part in the hierarchy while inactive. In
    # lockstep the two runs drift apart by 2e-8 (relative) within 3 s: nearly singular projected
    # tasks amplify the 1e-16 differences of the two kinematics passes; tick by tick they agree.
    "prioritised-repulsion": ("paper-dynamic-obstacle-improved", [*PRIORITISED, "control.duration=3.0"]),
    # Continuous joints (nq != nv): the kernel's posture error wrapped by whole turns against
    # the reference's pin.difference, across the base joint's ±π seam.
    "kinova-continuous": ("kinova-reach", ["control.duration=4.0"]),
}


@pytest.mark.parametrize("case", list(IDENTICAL))
def test_compiled_matches_reference_on_identical_states(case: str) -> None:
    """Columns, α and command of the compiled tick against the reference on the states of a
    reference run. Closed-loop lockstep is not used here: with full orientation tasks (and on
    Talos' 20 DoF) 1e-16 differences grow along the two trajectories (to 1e-3 rad/s² within
    2 s on talos-moving), which would measure that divergence, not the tick."""
    name, overrides = IDENTICAL[case]
    sc = load_scenario(name, [*overrides, "control.implementation=reference"])
    arrays = run_episode(sc).arrays
    ref_ep, fast_ep = build_episode(sc), build_episode(sc)
    fast = compile_controller(fast_ep.controller, fast_ep.world.scene(0.0))
    ref = ref_ep.controller
    for q, v, t in zip(arrays["q"], arrays["v"], arrays["t"], strict=True):
        ref.alpha = fast.alpha = arrays["alpha"][max(round(t / sc.control.dt) - 1, 0)].copy()
        a = ref.tick(q, v, ref_ep.world.scene(t))
        b = fast.tick(q, v, fast_ep.world.scene(t))
        np.testing.assert_allclose(fast.U, ref.columns, rtol=1e-9, atol=1e-9)
        assert a.result.status == b.result.status
        # On relaxed ticks α is determined only up to ~1e-7 where it does not move the command
        # (see test_compiled_matches_reference); the command itself still agrees to 1e-9.
        # With hierarchy columns, nearly dependent where the null space runs out (Talos' later
        # levels), a weight held by an active row moves by up to 6e-8 between the two paths'
        # inputs (columns 1e-14 apart); the UR5 cases agree to 1e-9 in lockstep.
        hierarchy = "tuner.columns=hierarchy" in overrides
        np.testing.assert_allclose(b.alpha, a.alpha, atol=1e-6 if a.result.status == "relaxed" else
                                   (1e-7 if hierarchy else 1e-9))  # fmt: skip
        # Escape ticks solve over (α, δ) together: with hierarchy columns, nearly dependent where
        # the null space runs out (Talos' last levels), the solver's answer moves by up to 6e-8
        # between the two paths' inputs (1e-14 apart); every other tick agrees to 1e-9.
        loose = a.result.status == "escape" and hierarchy
        np.testing.assert_allclose(b.command, a.command, atol=1e-7 * (1 + np.abs(a.command).max()) if loose else 1e-9)
        assert a.recovering == b.recovering
    if case == "stall-recovery":  # the case tests the recovery's objective: it must have driven
        assert arrays["recovering"].sum() > 50
        witnesses = [[(e.t_s, e.distance_rad, e.outcome) for e in c.recovery.events] for c in (fast, ref)]
        assert witnesses[0] == witnesses[1] and witnesses[0][0][2] == "reached"


def test_a_built_controller_is_ready_and_untouched_by_its_warm_up() -> None:
    """compile_controller runs one throwaway tick (so the first real one does not load or
    compile Numba code); the controller it returns starts as a fresh one would: weights at 1,
    no counts, no remembered scene, the reference's weights unchanged."""
    ep = build_episode(load_scenario("paper-static-improved"))
    scene = ep.world.scene(0.0)
    before = ep.controller.alpha.copy()
    fast = compile_controller(ep.controller, scene)
    assert (fast.alpha == 1.0).all() and fast.status_counts == {} and fast.scene_fallbacks == 0
    assert not fast._have_scene and fast._external_scene is None and fast.refreshes == 0
    np.testing.assert_array_equal(ep.controller.alpha, before)
    assert not fast._fresh[1].any() and not fast._valid[1].any()  # no scene kept from the warm-up


def test_the_first_controller_of_an_installation_says_it_compiles(tmp_path, monkeypatch, capsys) -> None:
    from softprio.cli import main

    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path))  # a fresh cache, as in a new installation
    ep = build_episode(load_scenario("paper-static"))
    compile_controller(ep.controller, ep.world.scene(0.0))
    err = capsys.readouterr().err
    assert "compiling the control tick, once per installation" in err and "compiled in" in err
    assert (tmp_path / next(p.name for p in tmp_path.glob("softprio-*.compiled"))).exists()
    compile_controller(build_episode(load_scenario("paper-static")).controller, ep.world.scene(0.0))
    assert capsys.readouterr().err == ""  # said once
    assert main(["compile"]) == 0
    assert "softprio: compiled the control tick (" in capsys.readouterr().out


def test_a_pose_task_reaches_its_se3_target_and_follows_a_new_rotation() -> None:
    """FramePoseTask: position and orientation in one 6-row column reach the target pose; a
    new target rotation assigned between ticks is followed by both paths alike."""
    import pinocchio as pin

    from softprio import Robot, SoftPriorityController, sim, tasks
    from softprio import objectives as g
    from softprio.tuners import QPTuner

    def build():
        robot = Robot.from_name("ur5")
        q0 = np.array([-2.8, -2.0, -1.15, 0.3, 0.4, 0.0])
        pin.framesForwardKinematics(robot.model, robot.data, q0)
        start = robot.data.oMf[robot.frame_id("tool0")].copy()
        turn = pin.rpy.rpyToMatrix(0.0, 0.0, 0.4)
        task = tasks.FramePoseTask("pose", "tool0", "goal", turn @ start.rotation, kp=25, kd=10)
        goal = start.translation + np.array([0.05, -0.08, 0.04])
        world = sim.World({"goal": sim.StaticMotion(goal)}, {})
        ctrl = SoftPriorityController(
            robot,
            [task, tasks.JointDampingTask("damping", kd=10)],
            [g.Objective(g.TargetDistance("tool0", "goal"))],
            [],
            QPTuner(),
            dt=0.01,
        )
        return robot, task, ctrl, world, q0, goal, start.rotation

    robot, task, ref, world, q0, goal, r0 = build()
    _, fast_task, fast_ref, _, _, _, _ = build()
    fast = compile_controller(fast_ref, world.scene(0.0))
    ref.bind(world.scene(0.0))
    plant = sim.KinematicPlant(q0, np.zeros(6), 0.01, "acceleration")
    for k in range(600):
        if k == 300:  # a new orientation target, live on both
            task.set_target_rotation(*pin.rpy.matrixToRpy(pin.rpy.rpyToMatrix(0.3, 0.0, -0.2) @ r0))
            fast_task.set_target_rotation(*pin.rpy.matrixToRpy(pin.rpy.rpyToMatrix(0.3, 0.0, -0.2) @ r0))
        scene = world.scene(k * 0.01)
        a, b = ref.tick(plant.q, plant.v, scene), fast.tick(plant.q, plant.v, scene)
        np.testing.assert_allclose(b.command, a.command, atol=1e-9 * (1 + np.abs(a.command).max()))
        if k == 299:
            placement = robot.data.oMf[robot.frame_id("tool0")]
            assert np.linalg.norm(placement.translation - goal) < 2e-3
            assert np.linalg.norm(pin.log3(placement.rotation @ task.target_rotation.T)) < 1e-2
        plant.step(a.command)
    robot.update(plant.q, plant.v)
    placement = robot.data.oMf[robot.frame_id("tool0")]
    assert np.linalg.norm(pin.log3(placement.rotation @ task.target_rotation.T)) < 1e-2
    assert np.linalg.norm(placement.translation - goal) < 2e-3 and fast.refreshes == 1


def test_compiled_cone_projection_is_the_reference_enumeration(rng: np.random.Generator) -> None:
    """The kernel's active-set cone projection (Lawson-Hanson) against the reference's
    enumeration of every active subset: random cones of 1 to MAX_ACTIVE rows in 3 to 7 joints,
    more rows than joints, nearly dependent rows (two links on one obstacle), and points inside,
    outside and on the cone's faces."""
    from softprio.fast.sliding import cone_projection as compiled_projection
    from softprio.safety import MAX_ACTIVE, cone_projection

    for trial in range(1500):
        k, nv = int(rng.integers(1, MAX_ACTIVE + 1)), int(rng.integers(3, 8))
        Gc = rng.normal(size=(k, nv)) * rng.uniform(0.01, 2.0)
        if trial % 3 == 0 and k > 1:
            Gc[1] = Gc[0] * (1 + 1e-7)
        x = rng.normal(size=nv) if trial % 2 else Gc.T @ rng.uniform(-1.0, 1.0, size=k)
        got = np.zeros(nv)
        compiled_projection(Gc, x, got)
        want = cone_projection(Gc, x)
        assert np.abs(got - want).max() <= 1e-9 * (1.0 + np.abs(want).max()), (trial, k, nv)
