"""Peer method ``pink``: Pink's differential IK (``pink.solve_ik``, fixed task costs) on the same
Pinocchio model, with every clearance constraint of the scenario as a Pink barrier.

Mapping (anything else raises :class:`~softprio.errors.ScenarioError` naming the element):

- ``frame_position`` → ``FrameTask`` with position cost = the weight of the scenario's
  ``target_distance`` objective on that frame (1 without one) and orientation cost 0, its target
  the measured target point;
- ``orientation`` / ``pose`` → ``FrameTask`` with orientation (and position) cost;
- ``axis_alignment`` → ``FrameTask`` on the frame's orientation, cost 0 about the aligned axis
  (its twist is free) and about none else, target the rotation that turns the axis onto its
  direction the shortest way;
- ``posture`` → ``PostureTask`` (masked joints get cost 0), ``damping`` → ``DampingTask``;
- task gains: Pink corrects the fraction ``gain`` of a task's error per step, softprio's
  velocity-level task q̇ = −k_p J⁺ e corrects k_p Δt of it, so ``gain = min(1, k_p Δt)``;
- every inequality constraint (clearance, segment, collision and self-collision rows) →
  :class:`ConstraintBarrier`, h = b − inflation − g(q) with softprio's own g and ∂g/∂q, and
  Pink's condition ∂h/∂q q̇ + k h ≥ 0 with the constraint's gain k. Pink's barriers are static:
  the obstacle's velocity (∂g/∂t) does not enter, as in Pink; the obstacle's measured position
  is read every tick;
- joint limits: Pink's ``ConfigurationLimit``, ``VelocityLimit`` and ``AccelerationLimit`` (the
  robot's a_max, from the previous tick's velocity).

Pink returns a joint velocity. At velocity level it is the command; at acceleration level the
command is (q̇_pink − q̇)/Δt, so that the plant reaches Pink's velocity at the end of the tick.
A tick whose IK QP has no solution (or a non-finite one: Pink's acceleration limit takes the
square root of a negative braking distance once a joint is beyond its limit) brakes at the
acceleration limit and is counted as a ``fallback``; every other tick's status is ``fixed``
(Pink's weights do not change) and its α column is 1.
"""

from __future__ import annotations

import logging
import time

import numpy as np
import pinocchio as pin

from softprio.controller import SoftPriorityController, TickOutput, check_joint_state
from softprio.errors import ScenarioError
from softprio.objectives.base import Constraint
from softprio.peers.common import DAMPING_COST, POSTURE_COST, finish_tick, frame_target, map_tasks, require
from softprio.robot import Robot
from softprio.scene import Scene
from softprio.tasks import PostureTask


def _pink():
    return require("pink", "method pink needs pin-pink: pip install 'softprio[peers]'")


class ConstraintBarrier:
    """Factory of the Pink barrier for one softprio inequality constraint (see the module
    docstring); built lazily so that importing softprio does not need Pink."""

    @staticmethod
    def make(constraint: Constraint, robot: Robot, scene_ref: list[Scene]):
        from pink.barriers import Barrier

        class _Barrier(Barrier):
            def __init__(self) -> None:
                super().__init__(dim=1, gain=constraint.gain, safe_displacement_gain=0.0)
                self.constraint = constraint

            def refresh(self) -> None:
                # Pink caches h and ∂h/∂q per q; the obstacle may have moved with q unchanged.
                self._Barrier__q_cache = None

            def compute_barrier(self, configuration) -> np.ndarray:
                ev = constraint.function.evaluate(robot, scene_ref[0])
                return np.array([constraint.bound - constraint.inflation - ev.value])

            def compute_jacobian(self, configuration) -> np.ndarray:
                ev = constraint.function.evaluate(robot, scene_ref[0])
                return -np.asarray(ev.gradient, dtype=float).reshape(1, -1)

        return _Barrier()


class PinkController:
    """Ticks like a softprio controller (``tick(q, q̇, scene) -> TickOutput``) with Pink's IK
    in place of the weight QP; ``base`` is the scenario's controller, whose tasks, objectives
    and constraints are mapped (and whose robot evaluates them)."""

    def __init__(self, base: SoftPriorityController, scene: Scene) -> None:
        pink = _pink()
        from pink.limits import AccelerationLimit, ConfigurationLimit, VelocityLimit

        if base.level == "torque":
            raise ScenarioError("method pink: control.level torque cannot be mapped (Pink is a velocity IK)")
        self.base, self.robot, self.dt = base, base.robot, base.dt
        self.version = pink.__version__
        robot = self.robot
        base.bind(scene)
        self._data = robot.model.createData()
        self._config = pink.Configuration(robot.model, self._data, pin.neutral(robot.model), copy_data=False)

        def posture(task, gain):
            t = pink.tasks.PostureTask(cost=POSTURE_COST, gain=gain)
            t.cost = POSTURE_COST * task.mask
            return t

        self._frames = map_tasks(  # (pink task, softprio task)
            base, "Pink",
            lambda task, position, orientation, gain: pink.tasks.FrameTask(
                task.frame, position_cost=position, orientation_cost=orientation, gain=gain),
            posture,
            lambda task: pink.tasks.DampingTask(cost=DAMPING_COST),
        )  # fmt: skip
        self.pink_tasks = [t for t, _ in self._frames]
        self._scene = [scene]
        self.barriers = []
        for c in base.constraints:
            if c.kind != "inequality":
                raise ScenarioError(f"method pink: equality constraint {c.function.name!r} cannot be a Pink barrier")
            self.barriers.append(ConstraintBarrier.make(c, robot, self._scene))
        self._acceleration = AccelerationLimit(robot.model, robot.limits.a_max.copy())
        self.limits = [ConfigurationLimit(robot.model), VelocityLimit(robot.model), self._acceleration]
        self._no_solution = pink.exceptions.NoSolutionFound
        self.status_counts: dict[str, int] = {}

    def _set_targets(self, scene: Scene) -> None:
        robot = self.robot
        for t, task in self._frames:
            target = frame_target(task, robot, scene)
            if target is not None:
                t.set_target(pin.SE3(*target))
            elif isinstance(task, PostureTask):
                t.set_target(robot.configuration(task.reference))

    def tick(self, q: np.ndarray, v: np.ndarray, scene: Scene) -> TickOutput:
        """Pink's command for joint state (q, q̇) and the measured scene (see the module docstring)."""
        start = time.perf_counter()
        check_joint_state(self.robot, q, v)
        base, robot = self.base, self.robot
        scene, fallback = base.checked_scene(scene)
        self._scene[0] = scene
        robot.update(q, v)
        self._config.update(np.asarray(q, dtype=float))
        self._set_targets(scene)
        for b in self.barriers:
            b.refresh()
        self._acceleration.set_last_integration(np.asarray(v, dtype=float), self.dt)
        solve = time.perf_counter()
        try:
            velocity = self._pink_solve()
        except self._no_solution:
            velocity = None
        return finish_tick(base, scene, v, velocity, time.perf_counter() - solve, start, fallback, self.status_counts)

    def _pink_solve(self) -> np.ndarray:
        import pink

        # Pink logs a warning on every tick that starts beyond a joint limit; the run summary
        # counts those ticks instead (``joint_limits``).
        previous = logging.root.manager.disable
        logging.disable(logging.WARNING)
        try:
            return pink.solve_ik(self._config, self.pink_tasks, self.dt, solver="daqp", limits=self.limits,
                                 barriers=self.barriers, safety_break=False)  # fmt: skip
        finally:
            logging.disable(previous)
