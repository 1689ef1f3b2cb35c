"""The real-time loop: a scenario's controller driving a robot connection at a fixed rate.

Per period, on the monotonic clock (:class:`~softprio.realtime.clock.RateClock`): read the
robot's measured state, check it is one the robot can be in, measure the scene, tick the
controller, map its command onto the level the robot accepts, check the command, and send it
with an expiry unless the deadline has passed. Anything that cannot be trusted ends in the safe
stop (:func:`~softprio.realtime.guard.brake_step` until the arm is at rest, then hold); what
happened is in the summary and the run folder holds every period up to the end.

Level mapping (documented in docs/guide/robot.md):

- the robot takes the controller's level (softprio's plants): the command is sent as it is;
- acceleration level on a velocity robot: the velocity target v_k = v_{k−1} + q̈_k Δt is
  integrated from the previous target (not the measured speed: the robot's velocity loop
  lags, and integrating the measurement would command that lag back);
- torque level on a velocity robot: the tick's joint accelerations q̈* (before inverse
  dynamics) are integrated the same way; the torques are recorded, not sent.

With an integrated target, the controller is given the measured joint positions and, by
default, the target velocity it integrated (``velocity_state="commanded"``): the robot's own
velocity loop follows the target some 10 ms behind (franky-sim's FR3: 5 periods at 500 Hz), and
an acceleration-level controller fed the lagging measured speed asks for the difference again
and again: on ``fr3-static`` it then saturated its ±10 rad/s² limits in a limit cycle, needed
slack on hundreds of ticks and ended 0.3 m short; with the commanded speed it reached the goal.
The measured speed is still checked every period (a speed the robot cannot have ends the run).
"""

from __future__ import annotations

import dataclasses
import math
import time
import warnings
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from softprio.connection.base import RobotConnection
from softprio.errors import ConnectionLostError, RobotFaultError, ScenarioError, SoftprioWarning, StartStateError
from softprio.limits import brake_step
from softprio.realtime.clock import RateClock, apply_process_settings, gc_frozen
from softprio.realtime.guard import Fault, Plausibility, check_command, check_state, check_torque
from softprio.runs.camera import CameraRun
from softprio.runs.checks import (
    centre_safety_distances,
    closest_mesh_distances,
    goal_reachability,
    joint_limit_excursion,
    true_margins,
)
from softprio.runs.metrics import summarize
from softprio.runs.output import RunResult, episode_meta
from softprio.runs.recorder import Recorder
from softprio.runs.runner import select_implementation, stack_positions
from softprio.scenario import Scenario, build_episode
from softprio.stall import tolerances

if TYPE_CHECKING:
    from softprio.controller import Controller
    from softprio.live import LiveView

#: Phases of a recorded period (column ``phase``).
CONTROL, SAFE_COMMAND, STOPPING = 0, 1, 2
#: Joint speed under which the stopped arm counts as at rest [rad/s].
REST_SPEED = 0.01
#: Longest safe stop recorded [s]: braking within the limits takes far less.
STOP_TIME = 2.0

SCENE_SOURCE = "the scenario's world through its sensor model (simulated, not measured)"


@dataclass(frozen=True)
class LoopSettings:
    """How the loop runs and what it refuses.

    Attributes:
        paced: release ticks on the wall clock (False: at once, for lock-step simulation).
        deadline: fraction of the period by which the command must be sent; a later one is
            dropped and the safe command (one braking step) is sent instead.
        max_misses: consecutive deadline misses that end the run in a safe stop.
        expiry_periods: a sent command is valid for this many periods at the robot, then the
            robot brakes by itself.
        scene_hold_age: [s] a scene measurement older than this makes every clearance that names
            an obstacle keep ``max_obstacle_speed × age`` more (its inflation), in steps of
            ``inflation_step`` of age rounded up: the obstacle may have come that much closer
            unseen.
        max_obstacle_speed: [m/s] the fastest any obstacle can move.
        inflation_step: [s] how finely the stale inflation follows the age (each change
            re-encodes the compiled tick, about half a millisecond).
        max_scene_age: [s] a scene measurement older than this ends the run in a safe stop.
        plausibility: bounds on measured states and commands.
        move_to_start: move the robot to the scenario's start posture first (a point-to-point
            joint motion: its path is not checked against obstacles).
        start_tolerance: [rad] largest joint difference between the measured and the scenario's
            start posture accepted without ``move_to_start``.
        cpus: pin the loop to these CPUs (None: leave as is).
        fifo_priority: run the loop SCHED_FIFO at this priority where permitted (None: do not try).
        velocity_state: with an integrated velocity target, the joint speed the controller is given:
            ``commanded`` (the target it integrated) or ``measured`` (the robot's). See the module's
            docstring for why commanded is the default.
        until_converged: [s] end the run once every objective has stayed within its convergence
            tolerance (:mod:`softprio.stall`) for this long; the scenario's duration is then the
            longest the run may take (None: always run the whole duration).
    """

    paced: bool = True
    deadline: float = 1.0
    max_misses: int = 10
    expiry_periods: float = 5.0
    scene_hold_age: float = 0.05
    max_obstacle_speed: float = 0.25
    inflation_step: float = 0.01
    max_scene_age: float = 0.2
    plausibility: Plausibility = field(default_factory=Plausibility)
    move_to_start: bool = False
    start_tolerance: float = 0.05
    cpus: list[int] | None = None
    fifo_priority: int | None = None
    velocity_state: str = "commanded"
    until_converged: float | None = None


def _mapping(level: str, connection: RobotConnection) -> tuple[str, bool]:
    """(level sent, integrate): what the loop sends for the controller's level."""
    if level in connection.levels:
        return level, False
    if "velocity" in connection.levels and level in ("acceleration", "torque"):
        return "velocity", True
    raise ScenarioError(f"control.level {level}: {connection.name} takes {', '.join(connection.levels)}; "
                        "use an acceleration- or velocity-level scene")  # fmt: skip


def _check_start(q_measured: np.ndarray, q_start: np.ndarray, tolerance: float, name: str) -> None:
    gap = np.abs(q_measured - q_start)
    if gap.max() > tolerance:
        j = int(np.argmax(gap))
        raise StartStateError(
            f"{name} is at {np.round(q_measured, 3).tolist()} rad, {gap[j]:.3f} rad from the scenario's start.q at "
            f"joint {j} (tolerance {tolerance:g} rad): move it there first (--move-to-start, a straight joint-space "
            "motion) or set start.q to the measured posture"
        )


class _Loop:
    """One run's loop state: the episode, the connection, the recorder and the counters."""

    def __init__(self, scenario: Scenario, connection: RobotConnection, settings: LoopSettings,
                 wrap: Callable[[Controller], Controller] | None, live: LiveView | None = None) -> None:  # fmt: skip
        self.live = live
        self.settings, self.connection = settings, connection
        ep = build_episode(scenario)
        ep.world.check_motions(scenario.control.duration, ep.controller.dt)
        self.ep, robot, base = ep, ep.robot, ep.controller
        if connection.dof != robot.nv:
            raise ScenarioError(f"{connection.name} has {connection.dof} joints; robot {robot.name!r} has {robot.nv}")
        self.period = period = base.dt
        if period < connection.period - 1e-12:
            raise ScenarioError(f"control.dt {period:g} s is shorter than {connection.name}'s period "
                                f"{connection.period:g} s")  # fmt: skip
        self.level, self.integrate = _mapping(base.level, connection)
        if settings.velocity_state not in ("commanded", "measured"):
            raise ValueError(f"velocity_state must be commanded or measured, got {settings.velocity_state!r}")
        self.commanded = self.integrate and settings.velocity_state == "commanded"
        #: Consecutive converged periods that end the run (None: run the whole duration).
        self.converged_periods = None
        if settings.until_converged is not None:
            if not settings.until_converged > 0:
                raise ValueError(f"until_converged must be a time > 0 [s] or None, got {settings.until_converged!r}")
            if not base.objectives:
                raise ScenarioError("until_converged: the scenario has no objectives to converge")
            self.converged_periods = max(1, round(settings.until_converged / period))
        self.tolerance = tolerances([o.function.kind for o in base.objectives])[0]
        self.converged_for = 0
        #: Why the loop ended: ``duration``, ``converged`` or ``fault``.
        self.ended = "duration"
        q_start = np.asarray(scenario.start.q, dtype=float)
        if settings.move_to_start:
            move = getattr(connection, "move_to", None)
            if move is None:
                raise ScenarioError(f"{connection.name} cannot move to a posture by itself")
            move(q_start)
        self.config = ep.robot.configuration if robot.nq != robot.nv else (lambda q: q)
        self.state = state = connection.read()
        q = self.config(state.q)
        _check_start(state.q, q_start, settings.start_tolerance, connection.name)
        world = ep.world
        base.bind(world.scene(0.0))
        self.ctrl, self.implementation = select_implementation(ep)
        if wrap is not None:
            self.ctrl = wrap(self.ctrl)
        robot.update(q, state.v)
        for c, m in zip(base.constraints, true_margins(ep, world.scene(0.0)), strict=True):
            if c.kind == "inequality" and m < 0:
                raise StartStateError(f"the measured start violates constraint {c.function.name!r} by "
                                      f"{-m * 1000:.1f} mm")  # fmt: skip
        # The first tick of a process dispatches the compiled paths (milliseconds): it runs
        # before the loop on a scratch copy of the episode, so neither the run's controller
        # (its weights' history) nor its sensor has seen anything.
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", SoftprioWarning)
            scratch = build_episode(scenario)
            scratch.controller.bind(scratch.world.scene(0.0))
            # A camera's scene needs its first frame; the dispatch needs only a scene.
            camera_sensor = getattr(scratch.sensor, "needs_robot_state", False)
            scene0 = scratch.world.scene(0.0) if camera_sensor else scratch.sensor.measure(0.0)
            select_implementation(scratch)[0].tick(q, state.v, scene0)
        lim = robot.limits
        self.v_max = np.minimum(connection.v_max, lim.v_max)
        self.a_max = np.minimum(connection.a_max, lim.a_max)
        self.ticks = round(scenario.control.duration / period)
        nv = robot.nv
        self.extra = {"phase": (), "jitter": (), "period": (), "loop_time": (), "io_time": (), "deadline_miss": (),
                      "robot_time": (), "sent": (nv,), "host_brakes": (), "scene_age": (),
                      "stale_inflation": ()}  # fmt: skip
        #: The constraints on an obstacle, with the inflation the scenario gave them.
        self.obstacle_rows = [(c, c.inflation) for c in base.constraints
                              if c.kind == "inequality" and getattr(c.function, "obstacle", None)]  # fmt: skip
        self.stale_inflation = 0.0
        self.scene_age = 0.0
        if base.level == "torque":
            self.extra["acceleration"] = (nv,)
        #: The camera's per-tick work (the blind policy), or None for a numeric scene sensor.
        self.camera = None
        if getattr(ep.sensor, "needs_robot_state", False):
            self.camera = CameraRun(ep, self.extra)
            # Lock step (unpaced) waits for each frame as a simulation does; paced, a tick takes
            # only the frames whose detection is done and never waits for the camera.
            ep.sensor.wait = not settings.paced
            ep.sensor.start()
            ep.sensor.observe(0.0, q)
            ep.sensor.measure(0.0)  # the first frame: every bound marker must be seen in it
        self.rec = Recorder(self.ticks + round(STOP_TIME / period) + 2, nv, base.n_weights, len(base.objectives),
                            len(base.constraints), len(world.obstacles), len(world.targets), self.extra,
                            nq=robot.nq)  # fmt: skip
        self.counts = {"deadline_misses": 0, "safe_commands": 0, "max_consecutive_misses": 0, "inflation_changes": 0}
        self.v_target = state.v.copy()
        self.q = self.q_good = q  # the configuration of the newest state, and of the last plausible one
        self.v_brake = state.v  # the braking model's joint velocities
        self.robot_time = state.robot_time - self.period
        self.last_out = None
        self.host_brakes = connection.report().watchdog_brakes
        self.clock = RateClock(period, settings.paced)
        self.previous_start: float | None = None
        self.t = 0.0

    # ------------------------------------------------------------------ per period
    def record(self, t: float, out, phase: int, sent: np.ndarray, release: float, start: float, io: float,
               miss: bool) -> None:  # fmt: skip
        state = self.state
        values = {"phase": phase, "jitter": start - release, "loop_time": time.monotonic() - start,
                  "period": 0.0 if self.previous_start is None else start - self.previous_start, "io_time": io,
                  "deadline_miss": miss, "robot_time": state.robot_time, "sent": sent,
                  "host_brakes": self.host_brakes, "scene_age": self.scene_age,
                  "stale_inflation": self.stale_inflation}  # fmt: skip
        if self.camera is not None:
            values |= self.camera.values()
        if "acceleration" in self.extra:
            values["acceleration"] = out.acceleration
        self.previous_start = start
        self.rec.record(t, self.q, state.v, out, None, None, None, values)

    def safe_command(self) -> np.ndarray:
        """One braking period at the level sent, from the loop's own velocity model (the
        integrated target, or the last plausible measured speed): a measurement that could not
        be trusted never shapes the stop."""
        v_old = self.v_brake
        self.v_brake = v_new = brake_step(v_old, self.a_max, self.period)
        if self.integrate:
            self.v_target = v_new
        if self.level == "velocity":
            return v_new
        a = (v_new - v_old) / self.period
        if self.level == "acceleration":
            return a
        robot = self.ep.robot
        robot.update(self.q_good, v_old)
        return robot.inverse_dynamics(a)

    def inflate(self, age: float) -> None:
        """Keep every obstacle's clearance ``max_obstacle_speed × age`` larger while its scene is
        older than ``scene_hold_age`` (age rounded up to ``inflation_step``)."""
        s = self.settings
        extra = 0.0
        if age > s.scene_hold_age:
            extra = s.max_obstacle_speed * math.ceil(age / s.inflation_step) * s.inflation_step
        if extra != self.stale_inflation:
            self.stale_inflation = extra
            self.counts["inflation_changes"] += 1
            for c, base in self.obstacle_rows:
                c.inflation = base + extra

    def checked_command(self, out) -> np.ndarray:
        """The command to send for the tick's output, checked (raises :class:`Fault`)."""
        p, period, v = self.settings.plausibility, self.period, self.state.v
        if self.integrate:
            accel = out.command if self.ep.controller.level == "acceleration" else out.acceleration
            # Over the robot's own elapsed time: a simulator slower than the wall clock (or a
            # robot clock that jitters) then still gets the acceleration the controller asked for.
            elapsed = min(max(self.state.robot_time - self.robot_time, 0.25 * period), 2.0 * period)
            command = self.v_target + accel * elapsed
            check_command(command, self.v_target, elapsed, self.v_max, self.a_max, p)
        elif self.level == "velocity":
            command = out.command
            check_command(command, v, period, self.v_max, self.a_max, p)
        elif self.level == "acceleration":
            command = out.command
            check_command(v + command * period, v, period, self.v_max, self.a_max, p)
        else:
            command = out.command
            check_torque(command, self.ep.robot.limits.tau_max)
        return command

    def run(self) -> Fault | None:
        """The loop until the duration is up or a fault; the fault, if any."""
        s, conn, clock, sensor = self.settings, self.connection, self.clock, self.ep.sensor
        ideal, shared = sensor.ideal, self.ep.world.shared_scene
        period, expiry, deadline = self.period, s.expiry_periods * self.period, s.deadline * self.period
        lim = self.ep.robot.limits
        end = self.ticks * period - 1e-9
        consecutive = 0
        clock.restart()
        if self.camera is not None:
            sensor.clock_origin = clock.start  # a live camera's frames on the loop's clock
        try:
            while True:
                slot, release = clock.wait()
                t = slot * period
                if t > end:
                    return None
                self.t = t
                start = time.monotonic()
                self.state = state = conn.read()
                io = time.monotonic() - start
                brakes = conn.report().watchdog_brakes
                if brakes != self.host_brakes:  # the host braked by itself: restart from the measured speed
                    self.host_brakes, self.v_target = brakes, state.v.copy()
                check_state(state.q, state.v, lim.q_min, lim.q_max, self.v_max, s.plausibility)
                self.q = self.q_good = self.config(state.q)
                self.v_brake = self.v_target if self.integrate else state.v
                if self.camera is not None:
                    sensor.observe(t, self.q)
                scene = shared(t) if ideal else sensor.measure(t)
                if self.camera is not None:  # the camera's blind policy, per body, in place of the scene's age
                    self.camera.before_tick(t, self.q, scene)
                    self.scene_age = self.camera.age
                elif not ideal:
                    self.scene_age = age = sensor.age(t)
                    if age > s.max_scene_age:
                        raise Fault("stale_scene", f"the newest scene measurement is {age:.3f} s old "
                                                   f"(limit {s.max_scene_age:g} s)")  # fmt: skip
                    self.inflate(age)
                try:
                    out = self.ctrl.tick(self.q, self.v_target if self.commanded else state.v, scene)
                except Exception as exc:
                    raise Fault("controller_exception", f"{type(exc).__name__}: {exc}") from exc
                command = self.checked_command(out)
                if self.camera is not None and self.camera.braking:
                    command = self.safe_command()  # an obstacle unseen too long, hold: brake
                self.robot_time = state.robot_time
                # Unpaced (lock step) there is no wall clock to be late against.
                miss = s.paced and time.monotonic() > release + deadline
                if miss:  # too late to be this period's command: the safe one goes instead
                    consecutive += 1
                    self.counts["deadline_misses"] += 1
                    self.counts["safe_commands"] += 1
                    self.counts["max_consecutive_misses"] = max(self.counts["max_consecutive_misses"], consecutive)
                    command = self.safe_command()
                else:
                    consecutive = 0
                    if self.integrate:
                        self.v_target = command
                sent = time.monotonic()
                conn.send(self.level, command, sent + expiry)
                io += time.monotonic() - sent
                self.last_out = out
                self.record(t, out, SAFE_COMMAND if miss else CONTROL, command, release, start, io, miss)
                if self.live is not None:
                    self.live.offer(t, self.q, out.alpha, scene)
                if consecutive >= s.max_misses:
                    raise Fault("deadline", f"{consecutive} consecutive ticks missed their deadline of "
                                            f"{deadline * 1e3:.2f} ms")  # fmt: skip
                if self.converged_periods is not None:
                    converged = bool(np.all(out.objective_errors <= self.tolerance))
                    self.converged_for = self.converged_for + 1 if converged else 0
                    if self.converged_for >= self.converged_periods:
                        self.ended = "converged"
                        return None
        except Fault as f:
            self.ended = "fault"
            return f
        except ConnectionLostError as exc:
            self.ended = "fault"
            return Fault("connection_lost", str(exc))
        except RobotFaultError as exc:
            self.ended = "fault"
            return Fault("robot_fault", str(exc))
        except Exception as exc:  # the connection failed in a way it does not name: the run still ends cleanly
            self.ended = "fault"
            return Fault("connection_lost", f"{conn.name}: {type(exc).__name__}: {exc}")

    def safe_stop(self) -> dict:
        """Brake to rest within the acceleration limits, one period at a time, then hold; every
        period is recorded (phase STOPPING). Returns how it went: whether it stopped, from what
        speed, in how long [s], and the largest measured joint speed at its end."""
        conn, period = self.connection, self.period
        expiry = self.settings.expiry_periods * period
        began = time.monotonic()
        v0 = float(np.abs(self.v_brake).max())
        lim = self.ep.robot.limits
        try:
            for k in range(round(STOP_TIME / period)):
                _, release = self.clock.wait()
                start = time.monotonic()
                state = conn.read()
                try:
                    check_state(state.q, state.v, lim.q_min, lim.q_max, self.v_max, self.settings.plausibility)
                    plausible = True
                except Fault:
                    plausible = False
                if plausible:
                    self.q = self.config(state.q)
                if plausible and not self.integrate:  # brake from what the robot really does
                    self.q_good, self.v_brake = self.q, state.v
                command = self.safe_command()
                sent = time.monotonic()
                conn.send(self.level, command, sent + expiry)
                io = time.monotonic() - start
                if plausible:
                    self.state = state
                    if self.last_out is not None:
                        out = dataclasses.replace(self.last_out, command=command, tick_time=0.0)
                        self.record(self.t + (k + 1) * period, out, STOPPING, command, release, start, io, False)
                if not np.any(self.v_brake) and plausible and float(np.abs(state.v).max()) < REST_SPEED:
                    break
            conn.hold()
        except Exception as exc:  # the stop could not be completed: say why, keep the periods recorded
            return {"stopped": False, "braked_from_rad_s": v0, "stop_time_s": None,
                    "error": f"{type(exc).__name__}: {exc}"}  # fmt: skip
        return {"stopped": True, "braked_from_rad_s": v0, "stop_time_s": time.monotonic() - began,
                "final_speed_rad_s": float(np.abs(self.state.v).max())}  # fmt: skip


def run_on_robot(
    scenario: Scenario,
    connection: RobotConnection,
    settings: LoopSettings | None = None,
    wrap: Callable[[Controller], Controller] | None = None,
    live: LiveView | None = None,
) -> RunResult:
    """Run ``scenario``'s controller on ``connection`` for the scenario's duration at 1/control.dt.

    Returns the run as :func:`~softprio.runs.runner.run_episode` does (arrays from the
    robot-reported states, meta, summary), with the loop's columns, ``summary["loop"]`` and
    ``summary["fault"]`` (None, or the kind, time and message of what ended the run, and how the
    safe stop went). Raises before the loop on a bad start (:class:`StartStateError`) or a level
    the robot does not take (:class:`ScenarioError`).
    """
    settings = settings or LoopSettings()
    loop = _Loop(scenario, connection, settings, wrap, live)
    notes = list(getattr(connection, "notes", [])) + apply_process_settings(settings.cpus, settings.fifo_priority)
    with gc_frozen(), warnings.catch_warnings():
        warnings.simplefilter("ignore", SoftprioWarning)  # the summary counts relaxed and fallback ticks
        fault = loop.run()
        stop: dict = {}
        if fault is not None and fault.kind not in ("connection_lost", "robot_fault"):
            stop = loop.safe_stop()
        if loop.camera is not None:
            loop.ep.sensor.close()
    arrays, meta, summary = _finish(loop, notes)
    summary["loop"] = _loop_summary(loop, arrays, notes)
    if loop.camera is not None:
        summary["camera"] = loop.camera.summary()
    summary["fault"] = None if fault is None else {"kind": fault.kind, "at_s": loop.t, "message": str(fault), **stop}
    summary["scene_source"] = SCENE_SOURCE
    if live is not None:
        summary["live"] = live.summary()
    return RunResult(arrays, meta, summary)


def _finish(loop: _Loop, notes: list[str]) -> tuple[dict, dict, dict]:
    """The arrays, meta and summary of the recorded periods, with the true margins and errors of
    the stopping periods (the controller did not tick there) and the post-run mesh check."""
    ep, rec = loop.ep, loop.rec
    n = rec.n
    t = rec.data["t"][:n].copy()
    targets, obstacles = ep.world.trajectories(t)
    rec.set_trajectories(stack_positions(obstacles, n), stack_positions(targets, n))
    arrays = rec.arrays()
    for k in np.flatnonzero(arrays["phase"] == STOPPING):
        scene = ep.world.scene(float(t[k]))
        ep.robot.update(arrays["q"][k], arrays["v"][k])
        arrays["margin_true"][k] = true_margins(ep, scene)
        arrays["objective_error"][k] = [o.function.error(ep.robot, scene) for o in ep.controller.objectives]
    meta = episode_meta(ep)
    mesh = closest_mesh_distances(ep, arrays)
    if mesh is not None:
        arrays["mesh_distance"] = mesh
    meta["centre_safety_distance"] = centre_safety_distances(ep)
    meta["implementation"] = loop.implementation
    meta["plant"] = {"type": "robot", "connection": loop.connection.name, "level_sent": loop.level,
                     "integrated": loop.integrate}  # fmt: skip
    meta["torque_limits"] = ep.robot.limits.tau_max.tolist()
    meta["infeasible_rows"] = dict(sorted(rec.infeasible_rows.items()))
    meta["loosened_ticks"] = rec.loosened_ticks
    meta["goal"] = goal_reachability(ep, ep.world.scene(float(t[-1]) if n else 0.0))
    meta["realtime_notes"] = notes
    summary = summarize(arrays, meta) if n else {}
    if n:
        summary["joint_limits"] = joint_limit_excursion(ep.robot, arrays["q"])
    return arrays, meta, summary


def _percentiles(x: np.ndarray, scale: float = 1e6) -> dict:
    if not x.size:
        return {"median": None, "p99": None, "max": None}
    return {"median": float(np.median(x) * scale), "p99": float(np.percentile(x, 99) * scale),
            "max": float(x.max() * scale)}  # fmt: skip


def command_to_state_latency(sent: np.ndarray, v: np.ndarray, period: float, most: int = 50) -> float | None:
    """[s] The lag L·period that best lines the measured joint velocities up with the velocity
    targets sent (least squares over the run); None when the targets hardly move (< 0.05 rad/s)."""
    if len(sent) < 2 * most or float(np.abs(sent).max()) < 0.05:
        return None
    errors = [float(np.mean((sent[: len(sent) - lag] - v[lag:]) ** 2)) for lag in range(most)]
    return int(np.argmin(errors)) * period


def _clock_rate(robot_time: np.ndarray, t: np.ndarray) -> float | None:
    """The robot's clock against the loop's: 1 on hardware; a simulator on a busy machine runs slower."""
    if len(t) < 2 or t[-1] <= t[0]:
        return None
    return float((robot_time[-1] - robot_time[0]) / (t[-1] - t[0]))


def _loop_summary(loop: _Loop, arrays: dict, notes: list[str]) -> dict:
    control = arrays["phase"] != STOPPING
    period = loop.period
    starts = arrays["period"][control][1:]
    report = loop.connection.report()
    latency = None
    if loop.level == "velocity":
        latency = command_to_state_latency(arrays["sent"][control], arrays["v"][control], period)
    ticks = int(control.sum())
    misses = loop.counts["deadline_misses"]
    return {
        "connection": loop.connection.name,
        "rate_hz": 1.0 / period,
        "level_sent": loop.level,
        "integrated_velocity": loop.integrate,
        "ticks": ticks,
        "ended": loop.ended,
        "skipped_slots": loop.clock.skipped,
        **loop.counts,
        "miss_rate": misses / ticks if ticks else None,
        "jitter_us": _percentiles(arrays["jitter"][control]),
        "period_us": _percentiles(starts),
        "loop_time_us": _percentiles(arrays["loop_time"][control]),
        "io_time_us": _percentiles(arrays["io_time"][control]),
        "tick_time_us": _percentiles(arrays["tick_time"][control]),
        "command_to_state_latency_s": latency,
        "robot_clock_rate": _clock_rate(arrays["robot_time"][control], arrays["t"][control]),
        "max_scene_age_s": float(arrays["scene_age"].max(initial=0.0)),
        "max_stale_inflation_m": float(arrays["stale_inflation"].max(initial=0.0)),
        "stale_ticks": int(np.sum(arrays["stale_inflation"][control] > 0)),
        "host": dataclasses.asdict(report),
        "notes": notes,
    }
