"""Peer method ``mink``: mink's differential IK (``mink.solve_ik``, fixed task costs) on the
MuJoCo model built from the same URDF (the MuJoCo plant's model: collision meshes as MuJoCo's
hulls, obstacles as mocap geoms), every clearance constraint a ``CollisionAvoidanceLimit``.

Mapping (anything else raises :class:`~softprio.errors.ScenarioError` naming the element):

- tasks as for Pink (:mod:`softprio.peers.common`): ``FrameTask`` on the MuJoCo body (or the
  plant's site) of the frame, costs from the objective weights, posture cost 1e-3 /rad, damping
  1e-4, gain min(1, k_p Δt);
- a ``collision_clearance`` / ``self_collision`` row → a ``CollisionAvoidanceLimit`` between the
  link's MuJoCo geoms and the obstacle's geom (or, measured from the centre, a sphere of the
  safety distance on it; or the other link's geoms), minimum distance = the safety distance
  (+ inflation) in MuJoCo's own distance, gain k Δt² (mink bounds a pair's approach per step
  by gain·(d − d_min)/Δt, so this is softprio's rate k), detection distance the row's activation
  margin; a point ``clearance`` → the plant's probe sphere at the point
  against a safety sphere. The obstacles' measured positions move their mocap bodies every tick;
  like mink, the limit has no obstacle-velocity term. mink drops pairs whose bodies are welded
  together or parent and child, so a row on a fixed base against a mocap obstacle (a child of the
  world) has no pair; such rows are listed in ``MinkController.dropped`` (no joint moves them);
- joint limits: mink's ``ConfigurationLimit`` and ``VelocityLimit``, and an acceleration limit of
  softprio's own (mink has none): ``abs(Δq/Δt − q̇) ≤ a_max Δt``.

Pink's conventions for the command, the fallback and the status apply (see there).
"""

from __future__ import annotations

import time

import numpy as np

from softprio.controller import SoftPriorityController, TickOutput, check_joint_state
from softprio.errors import ScenarioError
from softprio.objectives import Clearance, CollisionClearance, SelfCollisionClearance
from softprio.peers.common import DAMPING_COST, POSTURE_COST, finish_tick, frame_target, map_tasks, require
from softprio.scene import Scene
from softprio.tasks import PostureTask

#: Detection distance of a collision row whose activation margin is unbounded [m].
DETECTION_DISTANCE = 0.3


def _mink():
    return require("mink", "method mink needs mink and MuJoCo: pip install 'softprio[peers,physics]'")


class MinkController:
    """Ticks like a softprio controller with mink's IK in place of the weight QP."""

    def __init__(self, base: SoftPriorityController, scene: Scene, world) -> None:
        mink = _mink()
        import mujoco

        from softprio.sim.mujoco_plant import MujocoPlant

        if base.level == "torque":
            raise ScenarioError("method mink: control.level torque cannot be mapped (mink is a velocity IK)")
        self.base, self.robot, self.dt = base, base.robot, base.dt
        from importlib.metadata import version

        self.version = version("mink")
        robot = self.robot
        base.bind(scene)
        # The MuJoCo plant's model (same URDF, obstacle geoms, probes); every geom may collide in
        # mink's eyes, which pairs it considers is set by the limits below.
        plant = MujocoPlant(robot, robot.configuration(np.zeros(robot.nv)), np.zeros(robot.nv), base.dt, world,
                            base.constraints, base.dt)  # fmt: skip
        model = plant.model
        model.geom_contype[:] = 1
        model.geom_conaffinity[:] = 1
        self._model, self._plant = model, plant
        self._qadr, self._vadr = plant.qpos_indices, plant.qvel_indices
        self._mocap = dict(zip(plant.obstacle_names, plant.mocap_ids, strict=True))
        self.configuration = mink.Configuration(model)

        def frame(task, position, orientation, gain):
            name, kind = self._frame(task.frame)
            return mink.FrameTask(name, kind, position_cost=position, orientation_cost=orientation, gain=gain)

        self._frames = map_tasks(  # (mink task, softprio task)
            base, "mink", frame,
            lambda task, gain: mink.PostureTask(model, cost=POSTURE_COST * task.mask, gain=gain),
            lambda task: mink.DampingTask(model, cost=DAMPING_COST),
        )  # fmt: skip
        self.mink_tasks = [t for t, _ in self._frames]
        speeds = dict(zip(robot.joint_names, robot.limits.v_max, strict=True))
        self.limits = [mink.ConfigurationLimit(model), mink.VelocityLimit(model, speeds)]
        for j, c in enumerate(base.constraints):
            self.limits.append(self._collision_limit(mink, j, c))
        #: Constraints whose every geom pair mink's own filters drop (geoms welded to the world,
        #: e.g. a fixed base, against a mocap obstacle, a child of the world): no joint moves them.
        self.dropped = [c.function.name for c, lim in zip(base.constraints, self.limits[2:], strict=False)
                        if not lim.geom_id_pairs]  # fmt: skip
        self._acceleration = _acceleration_limit(mink, model.nv, self._vadr, robot.limits.a_max)
        self.limits.append(self._acceleration)
        self._no_solution = mink.NoSolutionFound
        self._mujoco = mujoco
        self.status_counts: dict[str, int] = {}

    def _frame(self, frame: str) -> tuple[str, str]:
        m = self._model
        sites = self._plant.frame_sites
        if sites.get(frame) is not None:
            return sites[frame], "site"
        try:
            m.body(frame)
        except KeyError:
            raise ScenarioError(
                f"method mink: frame {frame!r} is neither a body nor a site of the MuJoCo model; use a link frame"
            ) from None
        return frame, "body"

    def _collision_limit(self, mink, j: int, c):
        fn, plant = c.function, self._plant
        if c.kind != "inequality":
            raise ScenarioError(f"method mink: equality constraint {fn.name!r} cannot be a collision limit")
        collision, point = plant.collision_probes[j], plant.clearance_probes[j]
        if isinstance(fn, CollisionClearance | SelfCollisionClearance) and collision is not None:
            geoms, targets, offset = collision
            pairs, minimum = [(list(geoms), list(targets))], offset + c.inflation
        elif isinstance(fn, Clearance) and point is not None:
            probe, safety, radius = point
            pairs, minimum = [([probe], [safety])], c.inflation - radius
        else:
            raise ScenarioError(f"method mink: constraint {fn.name!r} ({fn.kind}) has no MuJoCo geoms to map")
        detection = DETECTION_DISTANCE if c.activation is None else c.activation
        # mink bounds the approach of a pair per step by gain·(d − d_min)/Δt (its QP variable is
        # Δq = q̇Δt), so gain = k Δt² gives softprio's approach rate k (d − d_min).
        return mink.CollisionAvoidanceLimit(self._model, pairs, gain=float(min(1.0, c.gain * self.dt**2)),
                                            minimum_distance_from_collisions=minimum,
                                            collision_detection_distance=minimum + detection)  # fmt: skip

    def _set_targets(self, scene: Scene) -> None:
        mink, robot = _mink(), self.robot
        for t, task in self._frames:
            target = frame_target(task, robot, scene)
            if target is not None:
                rotation, position = target
                t.set_target(mink.SE3.from_rotation_and_translation(mink.SO3.from_matrix(rotation), position))
            elif isinstance(task, PostureTask):
                qpos = np.zeros(self._model.nq)
                qpos[self._qadr] = robot.configuration(task.reference)
                t.set_target(qpos)

    def tick(self, q: np.ndarray, v: np.ndarray, scene: Scene) -> TickOutput:
        """mink's command for joint state (q, q̇) and the measured scene."""
        mink = _mink()
        start = time.perf_counter()
        check_joint_state(self.robot, q, v)
        base, robot = self.base, self.robot
        scene, fallback = base.checked_scene(scene)
        robot.update(q, v)
        data = self.configuration.data
        for name, (p, _) in scene.obstacles.items():
            data.mocap_pos[self._mocap[name]] = p
        qpos = data.qpos.copy()
        qpos[self._qadr] = q
        self.configuration.update(qpos)
        self._set_targets(scene)
        self._acceleration.v_prev = np.asarray(v, dtype=float)
        solve = time.perf_counter()
        try:
            dq = mink.solve_ik(self.configuration, self.mink_tasks, self.dt, solver="daqp", limits=self.limits)
            velocity = dq[self._vadr]
        except self._no_solution:
            velocity = None
        return finish_tick(base, scene, v, velocity, time.perf_counter() - solve, start, fallback, self.status_counts)


def _acceleration_limit(mink, nv: int, vadr: np.ndarray, a_max: np.ndarray):
    """``abs(Δq/Δt − q̇) ≤ a_max Δt`` on the robot's joints (mink has no acceleration limit)."""
    S = np.zeros((vadr.size, nv))
    S[np.arange(vadr.size), vadr] = 1.0

    class AccelerationLimit(mink.Limit):
        def __init__(self) -> None:
            self.v_prev = np.zeros(vadr.size)

        def compute_qp_inequalities(self, configuration, dt: float):
            G = np.vstack([S / dt, -S / dt])
            h = np.concatenate([self.v_prev + a_max * dt, -self.v_prev + a_max * dt])
            return mink.Constraint(G=G, h=h)

    return AccelerationLimit()
