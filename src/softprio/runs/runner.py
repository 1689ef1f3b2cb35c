"""Run one episode of a scenario: the loop from the start state to the recorded arrays, then
the post-run checks (:mod:`softprio.runs.checks`) and the summary; :func:`write_run`
(:mod:`softprio.runs.output`) writes its folder."""

from __future__ import annotations

import warnings
from typing import TYPE_CHECKING

import numpy as np
from tqdm import tqdm

from softprio.controller import Controller
from softprio.errors import SoftprioWarning, StartStateError
from softprio.peers import PEERS, make_peer
from softprio.runs.camera import CameraRun
from softprio.runs.checks import (
    centre_safety_distances,
    closest_mesh_distances,
    goal_reachability,
    joint_limit_excursion,
    margins_between_ticks,
    mujoco_clearances,
    true_margins,
)
from softprio.runs.metrics import summarize
from softprio.runs.output import RunResult, episode_meta
from softprio.runs.recorder import Recorder
from softprio.scenario import Scenario, build_episode
from softprio.scenario.build import Episode
from softprio.tuners import WeightTuner

if TYPE_CHECKING:
    from softprio.live import LiveView


class _ClosingSensor:
    """Closes a sensor that holds a worker (a camera's) when the loop ends, however it ends."""

    def __init__(self, sensor) -> None:
        self.sensor = sensor

    def __enter__(self):
        return self.sensor

    def __exit__(self, *exc) -> None:
        close = getattr(self.sensor, "close", None)
        if close is not None:
            close()


def stack_positions(positions: dict[str, np.ndarray], n: int) -> np.ndarray:
    """(n, len(positions), 3) from name → (n, 3), in the dict's order."""
    return np.stack(list(positions.values()), axis=1) if positions else np.zeros((n, 0, 3))


def select_implementation(ep: Episode) -> tuple[Controller, str]:
    """The controller to tick (compiled or reference) and a note saying which and why."""
    wanted = ep.scenario.control.implementation
    if ep.scenario.tuner.method in PEERS:  # a peer controller in place of softprio's
        return make_peer(ep.scenario.tuner.method, ep.controller, ep.world)
    if wanted == "reference":
        return ep.controller, "reference"
    from softprio.fast import NotCompilableError, compile_controller

    try:
        return compile_controller(ep.controller, ep.world.scene(0.0)), "compiled"
    except NotCompilableError as exc:
        if wanted == "compiled":
            raise
        return ep.controller, f"reference ({exc})"


def run_episode(
    scenario: Scenario, progress: bool = False, tuner: WeightTuner | None = None, checks: bool = True,
    live: LiveView | None = None,
) -> RunResult:
    """Simulate the scenario for its duration (with ``tuner`` instead of the scenario's, if
    given); raises on a bad start or bad input. ``checks=False`` skips the post-run checks
    (margins halfway between ticks, mesh distances to obstacle centres, MuJoCo's clearances, goal
    reachability) and
    the summary (left empty): for fitness evaluations that read only the recorded arrays."""
    ep = build_episode(scenario)
    ep.world.check_motions(scenario.control.duration, ep.controller.dt)
    if tuner is not None:
        ep.controller.tuner = tuner
    plant, sensor, world = ep.plant, ep.sensor, ep.world
    ep.controller.bind(world.scene(0.0))
    ctrl, implementation = select_implementation(ep)
    dt = ep.controller.dt
    ticks = round(scenario.control.duration / dt)
    ep.robot.update(plant.q, plant.v)
    start_margins = true_margins(ep, world.scene(0.0))
    for c, m in zip(ep.controller.constraints, start_margins, strict=True):
        if c.kind == "inequality" and m < 0:
            raise StartStateError(
                f"the start state violates constraint {c.function.name!r} by {-m * 1000:.1f} mm "
                "(e.g. it starts inside the safety sphere); move q0 or the obstacle"
            )
    physics = hasattr(plant, "clearances")  # the MuJoCo plant measures clearance itself
    nv, n_con, n_obs = ep.robot.nv, len(ep.controller.constraints), len(world.obstacles)
    extra: dict[str, tuple[int, ...]] = {}
    if ep.controller.level == "torque":
        extra["acceleration"] = (nv,)
    if physics:
        extra |= {"contacts": (), "applied_torque": (nv,), "physics_time": ()}
    exact_state = not physics or (plant.q_noise_std == 0 and plant.v_noise_std == 0)
    ideal_sensor = sensor.ideal
    camera = CameraRun(ep, extra) if getattr(sensor, "needs_robot_state", False) else None
    rec = Recorder(
        ticks,
        nv,
        ep.controller.n_weights,
        len(ep.controller.objectives),
        n_con,
        n_obs,
        len(world.targets),
        extra,
        nq=ep.robot.nq,
    )
    shared = world.shared_scene
    bar = tqdm(total=ticks, desc=scenario.name, unit="tick", delay=1.0, disable=not progress, leave=False)
    with warnings.catch_warnings(), _ClosingSensor(sensor):  # the summary reports every relaxed or fallback tick
        warnings.simplefilter("ignore", SoftprioWarning)
        for k in range(ticks):
            t = k * dt
            q_seen, v_seen = plant.measure()  # copies
            q, v = (q_seen, v_seen) if exact_state else (plant.q.copy(), plant.v.copy())
            if camera is not None:
                sensor.observe(t, q)  # a frame sees the arm where it truly is
            seen = shared(t) if ideal_sensor else sensor.measure(t)  # an ideal sensor's own answer
            if camera is not None:
                camera.before_tick(t, q_seen, seen)
            out = ctrl.tick(q_seen, v_seen, seen)
            if camera is not None:
                out = camera.after_tick(out, q_seen, v_seen)
            margins = errors = None  # the controller's own (the recorder copies them once, at the end)
            if not (ideal_sensor and exact_state):  # it saw a noisy/delayed scene or state: measure the truth
                truth = seen if ideal_sensor else world.scene(t)  # an ideal sensor returns the true scene
                ep.robot.update(q, v)
                margins = true_margins(ep, truth)
                errors = np.array([o.function.error(ep.robot, truth) for o in ep.controller.objectives])
            values: dict[str, np.ndarray | float] | None = None
            if extra:
                values = {}
                if "acceleration" in extra:
                    values["acceleration"] = out.acceleration
                if camera is not None:
                    values |= camera.values()
            plant.step(out.command)
            if physics:
                values |= {"contacts": plant.period_contacts, "applied_torque": plant.applied_torque,
                           "physics_time": plant.period_time}  # fmt: skip
            rec.record(t, q, v, out, margins, None, None, values, errors)
            if live is not None:
                live.offer(t, q, out.alpha, seen)
            if progress:
                bar.update()
    bar.close()
    # The true obstacle and target positions of every tick, from the world's motions at once.
    targets, obstacles = world.trajectories(np.arange(rec.n) * dt)
    rec.set_trajectories(stack_positions(obstacles, rec.n), stack_positions(targets, rec.n))
    arrays, meta = rec.arrays(), episode_meta(ep)
    if not checks:
        return RunResult(arrays, meta, {})
    if physics:  # MuJoCo's own clearances, replayed on the recorded states
        arrays["mujoco_margin"], arrays["mesh_clearance"] = mujoco_clearances(ep, arrays)
    if not physics:
        arrays["margin_between_ticks"] = margins_between_ticks(ep, arrays)
    mesh = closest_mesh_distances(ep, arrays)
    if mesh is not None:
        arrays["mesh_distance"] = mesh
    meta["centre_safety_distance"] = centre_safety_distances(ep)
    meta["implementation"] = implementation
    meta["plant"] = scenario.plant.model_dump() if physics else {"type": "kinematic"}
    if physics:  # how MuJoCo's substeps ran: compiled, or the bindings' loop and why
        meta["plant"]["stepping"] = plant.stepping
    meta["torque_limits"] = ep.robot.limits.tau_max.tolist()
    meta["infeasible_rows"] = dict(sorted(rec.infeasible_rows.items()))
    meta["loosened_ticks"] = rec.loosened_ticks
    meta["goal"] = goal_reachability(ep, world.scene(ticks * dt))
    summary = summarize(arrays, meta)
    summary["joint_limits"] = joint_limit_excursion(ep.robot, arrays["q"])
    if live is not None:
        summary["live"] = live.summary()
    if camera is not None:
        summary["camera"] = camera.summary()
    return RunResult(arrays, meta, summary)
