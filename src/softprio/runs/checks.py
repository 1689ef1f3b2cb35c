"""The post-run checks of an episode: true margins (at the ticks and halfway between them),
mesh distances to the obstacles' centres, MuJoCo's own clearances, goal reachability, the safety
distances a scene promises and the joint-limit excursion."""

from __future__ import annotations

import numpy as np

from softprio.objectives.base import GlobalFunction
from softprio.robot import Robot
from softprio.scenario.build import Episode


def true_margins(ep: Episode, true_scene) -> np.ndarray:
    return np.array([c.margin(c.function.evaluate(ep.robot, true_scene).value) for c in ep.controller.constraints])


def _margins_at(ep: Episode, q: np.ndarray, true_scene) -> np.ndarray:
    """The constraints' margins at configuration q from a placements-only pass (values need no
    Jacobians; ≈ 3× cheaper than the tick's full kinematics)."""
    ep.robot.update_placements(q)
    return true_margins(ep, true_scene)


def goal_reachability(ep: Episode, scene) -> dict:
    """Whether every position goal can be reached without violating a clearance constraint:
    a goal is unreachable when, in ``scene`` (the true world at the episode's end), the target
    point lies inside the safety distance of a clearance constraint on the frame that reaches
    it (a point clearance on that frame, or a capsule ending at it)."""
    from softprio.objectives import Clearance, SegmentClearance, TargetDistance

    reasons = []
    for o in ep.controller.objectives:
        fn = o.function
        if not isinstance(fn, TargetDistance):
            continue
        goal = scene.targets[fn.target][0]
        for c in ep.controller.constraints:
            g = c.function
            if c.kind != "inequality":
                continue
            if isinstance(g, SegmentClearance) and fn.frame in (g.frame_a, g.frame_b):
                d = float(np.linalg.norm(goal - scene.obstacles[g.obstacle][0])) - g.radius
            elif isinstance(g, Clearance) and g.frame == fn.frame:
                d = float(np.linalg.norm(goal - scene.obstacles[g.obstacle][0]))
            else:
                continue
            if -d > c.bound:  # g = −d would exceed b
                reasons.append(
                    f"goal {fn.target!r} lies {(-c.bound - d) * 1000:.1f} mm inside the safety distance of {g.name!r}"
                )
    return {"reachable": not reasons, "reasons": reasons}


def centre_safety_distances(ep: Episode) -> dict[str, float]:
    """Per obstacle, the largest safety distance [m] that a constraint on the robot's body
    measures from its centre (segment clearances, collision clearances with ``measure_from:
    centre``): the distance the scene promises to keep the whole robot from it. A scene that
    protects points only (the paper's tool point) promises nothing for the links."""
    from softprio.objectives import CollisionClearance, SegmentClearance

    out: dict[str, float] = {}
    for c in ep.controller.constraints:
        fn = c.function
        centre = isinstance(fn, SegmentClearance) or (isinstance(fn, CollisionClearance) and fn.from_centre)
        if centre and c.kind == "inequality":
            out[fn.obstacle] = max(out.get(fn.obstacle, 0.0), -c.bound)
    return out


def _mesh_queries(ep: Episode) -> tuple | None:
    """The collision model with a point obstacle per world obstacle (``measure:NAME``), the
    pair groups (movable robot geometries × each obstacle), the obstacle keys and the movable
    geometries' indices; None when the robot has no collision geometry or the world no obstacle."""
    if ep.robot.collision_model is None or ep.robot.collision_model.ngeoms == 0 or not ep.world.obstacles:
        return None
    from softprio.geometry import Shape

    model = ep.robot.collision
    keys = [f"measure:{n}" for n in ep.world.obstacles]
    for key in keys:
        model.add_obstacle(key, Shape("sphere"))
    objects = model.geometry.geometryObjects[: len(model.robot_geometries)]
    movable = [k for k, o in enumerate(objects) if o.parentJoint > 0]
    groups = [np.array([model.pair(objects[g].name, key, obstacle=True) for g in movable], dtype=np.int64)
              for key in keys]  # fmt: skip
    return model, groups, keys, movable


def mesh_distances(ep: Episode, arrays: dict[str, np.ndarray]) -> np.ndarray | None:
    """(ticks, n_obstacles): the smallest distance [m] from any of the robot's movable collision
    geometries (convex hulls of its URDF meshes, coal; those fixed to the world, such as a base
    or locked legs, cannot get out of the way and are left out) to each obstacle's centre, on the
    true trajectory and the true obstacle positions, at every tick; None when the robot has no
    collision geometry. :func:`closest_mesh_distances` finds the minimum over the run from a
    fraction of the ticks."""
    setup = _mesh_queries(ep)
    if setup is None:
        return None
    model, groups, keys, _ = setup
    # Per tick, a placements-only pass and the exact closest hull per obstacle (bounded search,
    # CollisionModel.min_distances), at the recorded true obstacle positions (world order).
    out = np.full((len(arrays["t"]), len(keys)), np.nan)
    for k, (q, centres) in enumerate(zip(arrays["q"], arrays["obstacles"], strict=True)):
        ep.robot.update_placements(q, frames=False)
        out[k] = model.min_distances(groups, dict(zip(keys, centres, strict=True)))
    return out


def closest_mesh_distances(ep: Episode, arrays: dict[str, np.ndarray]) -> np.ndarray | None:
    """As :func:`mesh_distances`, with only the ticks queried that could hold an obstacle's
    closest approach (:mod:`softprio.runs.mesh_check`: a Lipschitz bound in the joint angles
    and the obstacle's motion proves the others farther): the column minima are exact and
    equal :func:`mesh_distances`'s, the entries of ticks left out are NaN. Every tick is
    queried when a joint moving the geometry is not revolute, or a query hit a deep
    penetration (whose replacement distance the bound does not cover)."""
    from softprio.runs.mesh_check import closest_approach, joint_reach, wrapped_joints

    setup = _mesh_queries(ep)
    if setup is None:
        return None
    model, groups, keys, movable = setup
    reach = joint_reach(model, movable)
    if reach is None or not len(arrays["t"]):
        return mesh_distances(ep, arrays)
    deep = model.deep_penetrations
    qs = arrays["q"]
    theta = qs if not ep.robot.continuous.size else np.array([ep.robot.joint_positions(q) for q in qs])
    # Sampled every 64 ms (64 ticks at 1 kHz): at 1 kHz about 2 % of the ticks are queried in all.
    stride = max(2, round(0.064 / ep.controller.dt))
    _, out = closest_approach(
        model, groups, keys, theta, qs, arrays["obstacles"], reach, wrapped_joints(ep.robot), stride
    )
    return out if model.deep_penetrations == deep else mesh_distances(ep, arrays)


def _midpoints(ep: Episode, arrays: dict[str, np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """The configurations (T, nq) and times (T,) halfway through each control period."""
    h = 0.5 * ep.controller.dt
    q, v, cmd = arrays["q"], arrays["v"], arrays["command"]
    dq = v * h + 0.5 * cmd * h * h if ep.controller.motion_level == "acceleration" else cmd * h
    robot = ep.robot
    if robot.continuous.size:  # on the unit circle (Robot.integrate), row by row
        q_mid = np.array([robot.integrate(qk, dk) for qk, dk in zip(q, dq, strict=True)]).reshape(len(q), -1)
    else:
        q_mid = q + dq
    return q_mid, arrays["t"] + h


def margins_between_ticks(ep: Episode, arrays: dict[str, np.ndarray], every: bool = False) -> np.ndarray:
    """The true margin of every constraint halfway through each control period (ticks, n_c),
    exact where a halfway state can hold a column's minimum, NaN where it provably cannot
    (``every=True``: every halfway state evaluated).

    The kinematic plant integrates each command exactly (constant acceleration, or constant
    velocity, over Δt), so the state at t + Δt/2 is known in closed form; the obstacles are
    taken from the true world at that time. A command that moves fast can cross a safety
    sphere between two ticks while every tick looks safe: this is where it shows.

    Which halfway states are evaluated: a clearance margin changes no faster than the points of
    the robot part and the obstacle move, and a revolute joint turned by Δθ moves a point at
    most ``ρ·abs(Δθ)`` (:func:`softprio.runs.mesh_check.joint_reach`,
    :func:`~softprio.runs.mesh_check.frame_reach`). So ``m(t + Δt/2) ≥ m(t) − Σρ·abs(Δθ) −
    ‖Δp_obstacle‖``, from the tick's recorded true margin. Per
    column the halfway state with the lowest bound is evaluated, then every one whose bound is
    below the smallest margin found: the column minima are exact (tested against
    :func:`margins_between_ticks_reference`). Constraints without such a bound (other
    functions, non-revolute joints) have every halfway state evaluated.

    Constraints whose values follow from frame positions (point and segment clearances,
    :meth:`GlobalFunction.values_from_positions`) are evaluated for all states at once, the
    others state by state.
    """
    constraints = ep.controller.constraints
    out = np.zeros((len(arrays["t"]), len(constraints)))
    if not len(out) or not constraints:
        return out
    q_mid, t_mid = _midpoints(ep, arrays)
    low = None if every else _halfway_lower_bounds(ep, arrays, q_mid, t_mid)
    if low is None:
        return _margins_halfway(ep, q_mid, t_mid)
    first = np.unique(np.argmin(low, axis=0))
    out[:] = np.nan
    out[first] = _margins_halfway(ep, q_mid[first], t_mid[first])
    best = np.nanmin(out, axis=0)
    rest = np.flatnonzero((low < best).any(axis=1))
    rest = rest[np.isnan(out[rest, 0])]
    if len(rest):
        out[rest] = _margins_halfway(ep, q_mid[rest], t_mid[rest])
    return out


def mujoco_clearances(ep: Episode, arrays: dict[str, np.ndarray], every: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """What MuJoCo measures on a MuJoCo run's recorded states (:meth:`MujocoPlant.clearances_at`):
    the constraints' margins (ticks, n_c) and the robot meshes' distances to each obstacle (ticks,
    n_obstacles) [m]. Exact where measured; NaN at the ticks a Lipschitz bound in the joint angles
    and the obstacles' motion (:meth:`MujocoPlant.clearance_columns`,
    :func:`softprio.runs.mesh_check.bounded_minima`) proves unable to hold a column's minimum, so
    the column minima equal those of measuring every tick (``every=True``, tested)."""
    from softprio.runs.mesh_check import bounded_minima, wrapped_joints

    plant = ep.plant
    q, t = arrays["q"], arrays["t"]
    n_con, n_obs = len(ep.controller.constraints), len(ep.world.obstacles)

    def measure(k: int) -> np.ndarray:
        c = plant.clearances_at(q[k], float(t[k]))
        return np.concatenate([c.margin, c.mesh])

    out = np.full((len(t), n_con + n_obs), np.nan)
    columns = None if every or not len(t) else plant.clearance_columns()
    try:
        if columns is None:
            for k in range(len(t)):
                out[k] = measure(k)
        else:
            reach, obstacle = columns
            first = measure(0)
            live = np.flatnonzero(np.isfinite(first))  # the columns MuJoCo measures
            if live.size:
                centres = np.zeros((len(t), live.size, 3))
                moving = obstacle[live] >= 0
                centres[:, moving] = arrays["obstacles"][:, obstacle[live][moving]]
                theta = q if not ep.robot.continuous.size else np.array([ep.robot.joint_positions(x) for x in q])
                stride = max(2, round(0.064 / ep.controller.dt))
                _, values = bounded_minima(lambda k: measure(k)[live], live.size, theta, centres, reach[live],
                                           wrapped_joints(ep.robot), stride)  # fmt: skip
                out[:, live] = values
    finally:
        plant.end_replay()
    return out[:, :n_con], out[:, n_con:]


def _halfway_lower_bounds(
    ep: Episode, arrays: dict[str, np.ndarray], q_mid: np.ndarray, t_mid: np.ndarray
) -> np.ndarray | None:
    """(ticks, n_c) lower bounds of the halfway margins from the ticks' true margins (see
    :func:`margins_between_ticks`); None when some constraint has no bound."""
    from softprio.objectives import Clearance, CollisionClearance, SegmentClearance, SelfCollisionClearance
    from softprio.runs.mesh_check import angle_steps, frame_reach, joint_reach, wrapped_joints

    robot = ep.robot
    pmodel = robot.model
    reaches, shifts = [], []
    _, mid_obstacles = ep.world.trajectories(t_mid)
    names = list(ep.world.obstacles)
    for c in ep.controller.constraints:
        fn = c.function
        if isinstance(fn, Clearance):
            reach = frame_reach(pmodel, robot.frame_id(fn.frame))
        elif isinstance(fn, SegmentClearance):
            a, b = frame_reach(pmodel, robot.frame_id(fn.frame_a)), frame_reach(pmodel, robot.frame_id(fn.frame_b))
            reach = None if a is None or b is None else np.maximum(a, b)
        elif isinstance(fn, CollisionClearance):  # bound to the robot's shared collision model
            model = robot.collision
            reach = joint_reach(model, [model.geometry.getGeometryId(fn.geometry)])
        elif isinstance(fn, SelfCollisionClearance):
            model = robot.collision
            ids = [model.geometry.getGeometryId(g) for g in (fn.first, fn.second)]
            a, b = joint_reach(model, ids[:1]), joint_reach(model, ids[1:])
            reach = None if a is None or b is None else a + b
        else:
            reach = None
        if reach is None:
            return None
        reaches.append(reach)
        obstacle = getattr(fn, "obstacle", None)
        if obstacle is None:
            shifts.append(np.zeros(len(t_mid)))
        else:
            at_ticks = arrays["obstacles"][:, names.index(obstacle)]
            shifts.append(np.linalg.norm(mid_obstacles[obstacle] - at_ticks, axis=1))
    theta = np.array([robot.joint_positions(x) for x in arrays["q"]]) if robot.continuous.size else arrays["q"]
    theta_mid = np.array([robot.joint_positions(x) for x in q_mid]) if robot.continuous.size else q_mid
    moved = angle_steps(theta_mid, theta, wrapped_joints(robot)) @ np.array(reaches).T  # (ticks, n_c)
    return arrays["margin_true"] - moved - np.array(shifts).T


def _margins_halfway(ep: Episode, q_mid: np.ndarray, t_mid: np.ndarray) -> np.ndarray:
    """The true margins (len(q_mid), n_c) at the given halfway configurations and times."""
    constraints = ep.controller.constraints
    out = np.zeros((len(q_mid), len(constraints)))
    _, obstacles = ep.world.trajectories(t_mid)
    fns = [c.function for c in constraints]
    rest = [j for j, fn in enumerate(fns) if type(fn).values_from_positions is GlobalFunction.values_from_positions]
    if rest:  # one placements pass per state for those, whose tracked positions serve the others
        positions = np.empty((len(q_mid), *ep.robot.position.shape))
        for k, (q, t) in enumerate(zip(q_mid, t_mid, strict=True)):
            ep.robot.update_placements(q)
            positions[k] = ep.robot.position
            scene = ep.world.scene(float(t))
            out[k, rest] = [constraints[j].margin(fns[j].evaluate(ep.robot, scene).value) for j in rest]
    else:
        positions = ep.robot.tracked_positions(q_mid)
    for j, c in enumerate(constraints):
        if j not in rest:
            out[:, j] = c.margin(c.function.values_from_positions(positions, obstacles))
    return out


def margins_between_ticks_reference(ep: Episode, arrays: dict[str, np.ndarray]) -> np.ndarray:
    """:func:`margins_between_ticks` state by state (each constraint's full evaluation)."""
    q_mid, t_mid = _midpoints(ep, arrays)
    out = np.zeros((len(arrays["t"]), len(ep.controller.constraints)))
    for k, (q, t) in enumerate(zip(q_mid, t_mid, strict=True)):
        out[k] = _margins_at(ep, q, ep.world.scene(float(t)))
    return out


def joint_limit_excursion(robot: Robot, q: np.ndarray) -> dict:
    """How far the recorded configurations (ticks, nq) went beyond the joint position limits:
    the largest excursion [rad or m] (0 within them) and the ticks with any joint beyond."""
    positions = q if not robot.continuous.size else np.array([robot.joint_positions(x) for x in q])
    lim = robot.limits
    beyond = np.maximum(positions - lim.q_max, lim.q_min - positions).max(axis=1, initial=-np.inf)
    return {"max_excursion": float(beyond.max(initial=0.0)), "ticks_beyond": int(np.sum(beyond > 0.0))}
