"""Turn a validated :class:`Scenario` into the objects of one episode."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin

from softprio.controller import SoftPriorityController
from softprio.errors import ScenarioError, UnknownFrameError
from softprio.geometry import Shape
from softprio.limits import LimitSettings
from softprio.objectives import (
    AxisAlignment,
    Clearance,
    CollisionClearance,
    Constraint,
    GazeAlignment,
    Objective,
    PoseDistance,
    SegmentClearance,
    SelfCollisionClearance,
    TargetDistance,
)
from softprio.objectives.base import safe_activation
from softprio.robot import Robot
from softprio.safety import SafetySettings
from softprio.scenario import schema as s
from softprio.sim import (
    CircularMotion,
    KinematicPlant,
    LinearMotion,
    Motion,
    Obstacle,
    RandomWaypointMotion,
    SceneSensor,
    StaticMotion,
    World,
)
from softprio.tasks import (
    AxisAlignmentTask,
    FramePoseTask,
    FramePositionTask,
    GazeTask,
    JointDampingTask,
    OrientationTask,
    PostureTask,
    RepulsionTask,
    Task,
)
from softprio.tuners import make_tuner

if TYPE_CHECKING:
    from softprio.sim.mujoco_plant import MujocoPlant


@dataclass
class Episode:
    """Everything one run needs."""

    scenario: s.Scenario
    robot: Robot
    controller: SoftPriorityController
    plant: KinematicPlant | MujocoPlant
    world: World
    sensor: SceneSensor  # or a CameraSceneSensor (softprio.perception), same interface


def _check_pose_targets(scenario: s.Scenario) -> None:
    """A pose objective with a pose task of its frame and target follows the task's rotation: its
    own rpy must be left out or equal the task's; without such a task it needs one."""
    for i, o in enumerate(scenario.objectives):
        if not isinstance(o, s.PoseDistanceSpec):
            continue
        same = [t for t in scenario.tasks if isinstance(t, s.PoseSpec) and (t.frame, t.target) == (o.frame, o.target)]
        where = f"objectives.{i}"
        if len(same) == 1 and o.rpy is not None and not np.allclose(o.rpy, same[0].rpy):
            raise ScenarioError(f"{where}: pose_distance on {o.frame!r} → {o.target!r} follows task "
                                f"{same[0].name!r}, whose rpy is {same[0].rpy}; leave out its rpy {o.rpy} (one "
                                "target, one place)")  # fmt: skip
        if len(same) != 1 and o.rpy is None:
            raise ScenarioError(f"{where}: pose_distance needs rpy (no single pose task on {o.frame!r} → "
                                f"{o.target!r} to follow)")  # fmt: skip


def build_robot(spec: s.RobotSpec) -> Robot:
    """The scenario's robot."""
    if spec.urdf is not None:
        robot = Robot.from_urdf(spec.urdf, spec.mesh_dir, np.asarray(spec.acceleration_limit))
    elif spec.urdf_string is not None:
        dirs = [spec.mesh_dir] if spec.mesh_dir else []
        robot = Robot.from_urdf_string(spec.urdf_string, dirs, np.asarray(spec.acceleration_limit))
    elif spec.mjcf is not None:
        robot = Robot.from_mjcf(spec.mjcf, np.asarray(spec.acceleration_limit))
    elif spec.description is not None:
        robot = Robot.from_description(spec.description, np.asarray(spec.acceleration_limit))
    else:
        robot = Robot.from_name(spec.name or "", np.asarray(spec.acceleration_limit), spec.locked_joints or None)
    if spec.joint_damping is not None:
        if isinstance(spec.joint_damping, list):
            _check_length(spec.joint_damping, robot.nv, "robot.joint_damping")
        robot.set_joint_damping(np.asarray(spec.joint_damping))
    return robot


def build_motion(spec: s.MotionSpec, seed: int) -> Motion:
    """A world motion from its spec (random walks seeded from the scenario seed)."""
    if isinstance(spec, s.StaticSpec):
        return StaticMotion(spec.position)
    if isinstance(spec, s.LinearSpec):
        return LinearMotion(spec.position, spec.velocity)
    if isinstance(spec, s.CircularSpec):
        return CircularMotion(spec.center, spec.radius, spec.rate, spec.normal, spec.phase)
    return RandomWaypointMotion(
        spec.start,
        spec.low,
        spec.high,
        spec.speed,
        spec.seed if spec.seed is not None else seed,
        spec.pause,
    )


def build_world(spec: s.WorldSpec, seed: int) -> World:
    """Targets and obstacles; each random motion gets its own seed stream."""
    seeds = np.random.SeedSequence(seed).spawn(len(spec.targets) + len(spec.obstacles))
    ints = [int(sq.generate_state(1)[0]) for sq in seeds]
    targets = {k: build_motion(t.motion, ints[i]) for i, (k, t) in enumerate(spec.targets.items())}
    off = len(spec.targets)
    obstacles = {
        k: Obstacle(build_motion(o.motion, ints[off + i]), o.radius, build_shape(o))
        for i, (k, o) in enumerate(spec.obstacles.items())
    }
    return World(targets, obstacles)


def build_task(spec: s.TaskSpec) -> Task:
    """A sub-task controller from its spec."""
    if isinstance(spec, s.DampingSpec):
        return JointDampingTask(spec.name, spec.kd)
    common = {"kp": spec.kp, "kd": spec.kd}
    if isinstance(spec, s.FramePositionSpec):
        return FramePositionTask(spec.name, spec.frame, spec.target, damping=spec.damping, **common)
    if isinstance(spec, s.AxisAlignmentTaskSpec):
        return AxisAlignmentTask(spec.name, spec.frame, spec.axis, spec.direction, damping=spec.damping, **common)
    if isinstance(spec, s.OrientationSpec):
        rot = pin.rpy.rpyToMatrix(*spec.rpy)
        return OrientationTask(spec.name, spec.frame, rot, damping=spec.damping, **common)
    if isinstance(spec, s.PoseSpec):
        rot = pin.rpy.rpyToMatrix(*spec.rpy)
        return FramePoseTask(spec.name, spec.frame, spec.target, rot, damping=spec.damping, **common)
    if isinstance(spec, s.GazeSpec):
        return GazeTask(spec.name, spec.frame, spec.axis, spec.target, damping=spec.damping, **common)
    if isinstance(spec, s.PostureSpec):
        return PostureTask(spec.name, np.asarray(spec.q), mask=spec.mask, **common)
    return RepulsionTask(spec.name, spec.frame, spec.obstacle, spec.distance, damping=spec.damping, **common)


def build_function(
    spec: s.TargetDistanceSpec
    | s.AxisAlignmentSpec
    | s.ClearanceSpec
    | s.SegmentClearanceSpec
    | s.GazeAlignmentSpec
    | s.PoseDistanceSpec,
) -> TargetDistance | AxisAlignment | Clearance | SegmentClearance | GazeAlignment | PoseDistance:
    """A global function g from its spec."""
    if isinstance(spec, s.PoseDistanceSpec):  # without rpy it follows its pose task (checked by the builder)
        rot = pin.rpy.rpyToMatrix(*spec.rpy) if spec.rpy is not None else np.eye(3)
        return PoseDistance(spec.frame, spec.target, rot, spec.angle_scale, spec.form)
    if isinstance(spec, s.GazeAlignmentSpec):
        return GazeAlignment(spec.frame, spec.axis, spec.target)
    if isinstance(spec, s.SegmentClearanceSpec):
        return SegmentClearance(spec.frame_a, spec.frame_b, spec.obstacle, spec.radius)
    if isinstance(spec, s.TargetDistanceSpec):
        return TargetDistance(spec.frame, spec.target, spec.form)
    if isinstance(spec, s.AxisAlignmentSpec):
        return AxisAlignment(spec.frame, spec.axis, spec.direction)
    return Clearance(spec.frame, spec.obstacle)


def build_shape(spec: s.ObstacleSpec) -> Shape:
    """The obstacle's geometry (fixed orientation from its rpy)."""
    rot = pin.rpy.rpyToMatrix(*spec.rpy)
    return Shape(
        spec.shape,
        radius=spec.radius,
        size=None if spec.size is None else tuple(spec.size),  # type: ignore[arg-type]
        length=spec.length or 0.0,
        rotation=tuple(map(tuple, rot)),
    )


#: Approach speed [m/s] the default activation margin of collision rows is sized for.
ACTIVATION_SPEED = 1.0


def build_collision_constraints(
    spec: s.ConstraintCollisionClearance | s.ConstraintSelfCollision, index: int, robot: Robot, world: s.WorldSpec,
    dt: float,
) -> list[Constraint]:  # fmt: skip
    """One constraint row per selected geometry (or geometry pair), names checked."""
    field = f"field 'constraints.{index}'"
    try:
        collision = robot.collision
    except UnknownFrameError as exc:
        raise ScenarioError(f"{field}: {exc}") from exc
    activation = spec.activation or safe_activation(spec.gain, ACTIVATION_SPEED, dt)
    bound = -spec.safety_distance
    if isinstance(spec, s.ConstraintCollisionClearance):
        if spec.obstacle not in world.obstacles:
            raise ScenarioError(
                f"{field}.obstacle: no obstacle {spec.obstacle!r}; the world has {list(world.obstacles)}"
            )
        shape = build_shape(world.obstacles[spec.obstacle]) if spec.measure_from == "surface" else Shape("sphere")
        try:
            names = collision.select(spec.links)
        except UnknownFrameError as exc:
            raise ScenarioError(f"{field}.links: {exc}") from exc
        functions = [CollisionClearance(n, spec.obstacle, shape, separation_time=spec.separation_time) for n in names]
    else:
        pairs = collision.self_pairs() if spec.pairs == "srdf" else [tuple(p) for p in spec.pairs]
        known = set(collision.robot_geometries)
        for a, b in pairs:
            if a not in known or b not in known:
                raise ScenarioError(f"{field}.pairs: unknown geometry in {[a, b]}; the robot has {sorted(known)}")
        functions = [SelfCollisionClearance(a, b) for a, b in pairs]
    return [Constraint(fn, bound, spec.gain, "inequality", spec.inflation, activation) for fn in functions]


def build_safety(spec: s.SafetySpec, nv: int, task_names: list[str]) -> SafetySettings:
    """The safety settings, with task names and the circulation direction checked."""
    if spec.slide_tasks is not None:
        unknown = [n for n in spec.slide_tasks if n not in task_names]
        if unknown:
            raise ScenarioError(f"field 'safety.slide_tasks': unknown tasks {unknown}; tasks are {task_names}")
    _check_length(spec.circulation_direction, nv, "safety.circulation_direction")
    fields = spec.model_dump()
    for key in ("slide_tasks", "circulation_direction"):
        fields[key] = None if fields[key] is None else tuple(fields[key])
    try:
        return SafetySettings(**fields)
    except ValueError as exc:
        raise ScenarioError(f"field 'safety': {exc}") from exc


def _check_length(values: list | None, n: int, field: str) -> None:
    if values is not None and len(values) != n:
        raise ScenarioError(f"field '{field}': has {len(values)} entries, the robot has {n} joints")


def build_episode(scenario: s.Scenario) -> Episode:
    """Robot, controller, plant, world and sensor of a scenario (names checked here)."""
    robot = build_robot(scenario.robot)
    nv = robot.nv
    _check_length(scenario.start.q, nv, "start.q")
    _check_length(scenario.start.v, nv, "start.v")
    for i, t in enumerate(scenario.tasks):
        if isinstance(t, s.PostureSpec):
            _check_length(t.q, nv, f"tasks.{i}.q")
            _check_length(t.mask, nv, f"tasks.{i}.mask")
    if isinstance(scenario.robot.acceleration_limit, list):
        _check_length(scenario.robot.acceleration_limit, nv, "robot.acceleration_limit")

    tasks = [build_task(t) for t in scenario.tasks]
    for task in tasks:  # variable damping of every damped-least-squares inverse
        task.damping_max = scenario.control.singular_damping
        task.singular_threshold = scenario.control.singular_threshold
    _check_pose_targets(scenario)
    objectives = [Objective(build_function(o), o.weight, o.tolerance) for o in scenario.objectives]
    constraints: list[Constraint] = []
    for i, c in enumerate(scenario.constraints):
        if isinstance(c, s.ConstraintCollisionClearance | s.ConstraintSelfCollision):
            constraints += build_collision_constraints(c, i, robot, scenario.world, scenario.control.dt)
        else:
            constraints.append(Constraint(build_function(c), float(c.bound), c.gain, c.kind, c.inflation))  # type: ignore[arg-type]
    tuner_spec = scenario.tuner
    _check_length(tuner_spec.fixed_weights, len(tasks), "tuner.fixed_weights")  # checked whatever the method
    if tuner_spec.method == "qp":
        tuner = make_tuner(
            "qp",
            q_rule=tuner_spec.q_rule,
            q_fixed=tuner_spec.q_fixed,
            smoothing=tuner_spec.smoothing,
            smoothing_rule=tuner_spec.smoothing_rule,
            solver=tuner_spec.solver,
            slack_weight=tuner_spec.slack_weight,
            priority_weight=tuner_spec.priority_weight,
            priority_decay=tuner_spec.priority_decay,
        )
    elif tuner_spec.method == "bo":
        from softprio.tuners.bayesian import BayesianTuner

        tuner = BayesianTuner(
            tuner_spec.bo_evaluations, tuner_spec.bo_init_points,
            max(1, round(1.0 / (tuner_spec.bo_retune_rate * scenario.control.dt))), tuner_spec.bo_horizon,
            seed=scenario.seed,
        )  # fmt: skip
    elif tuner_spec.method == "learned":
        from softprio.tuners.scheduled import ScheduledWeights, WeightSchedule

        schedule = WeightSchedule.load(tuner_spec.weights_file or "")
        if schedule.n_tasks != len(tasks):
            raise ScenarioError(
                f"field 'tuner.weights_file': {tuner_spec.weights_file} has weights for {schedule.n_tasks} tasks, "
                f"the scenario has {len(tasks)}"
            )
        tuner = ScheduledWeights(schedule, scenario.control.dt)
    else:  # fixed; a peer method (pink) is built on the fixed-weight controller it replaces
        tuner = make_tuner("fixed", weights=tuner_spec.fixed_weights)
    control = scenario.control
    safety = build_safety(scenario.safety, nv, [t.name for t in tasks])
    try:
        controller = SoftPriorityController(
            robot, tasks, objectives, constraints, tuner, control.dt, control.level,
            LimitSettings(**scenario.limits.model_dump()), safety,
            implementation="reference",  # the episode's runner compiles it (control.implementation)
            columns=tuner_spec.columns,
        )  # fmt: skip
    except ValueError as exc:  # e.g. an axis objective that fights its task: name it as a scenario error
        raise ScenarioError(f"scenario {scenario.name!r}: {exc}") from exc
    world = build_world(scenario.world, scenario.seed)
    if scenario.sensor.camera is not None:
        from softprio.perception.setup import camera_sensor

        sensor = camera_sensor(scenario, world, robot)
    else:
        sensor = SceneSensor(
            world,
            scenario.sensor.rate,
            scenario.sensor.noise_std,
            scenario.sensor.latency,
            seed=scenario.seed + 1,
            estimator=scenario.sensor.estimator,
            window=scenario.sensor.window,
        )
    v0 = np.zeros(nv) if scenario.start.v is None else np.asarray(scenario.start.v)
    if scenario.plant.type == "mujoco":
        from softprio.sim.mujoco_plant import MujocoPlant

        ps = scenario.plant
        n_sub = control.dt / ps.timestep
        if ps.timestep > control.dt or abs(n_sub - round(n_sub)) > 1e-9 * n_sub:
            raise ScenarioError(f"field 'plant.timestep': {ps.timestep} s must divide control.dt = {control.dt} s")
        plant: KinematicPlant | MujocoPlant = MujocoPlant(
            robot, np.asarray(scenario.start.q), v0, control.dt, world, constraints, ps.timestep,
            ps.q_noise_std, ps.v_noise_std, seed=scenario.seed + 2,
        )  # fmt: skip
    else:
        plant = KinematicPlant(robot.configuration(scenario.start.q), v0, control.dt, control.level, robot)
    return Episode(scenario, robot, controller, plant, world, sensor)
