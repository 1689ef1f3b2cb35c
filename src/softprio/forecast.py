"""Forecast of the global objectives and constraints a horizon ahead, for given weights.

Used by tuners that search over α by simulation (the paper's Bayesian-optimisation
baseline, Sec. III-C): φ(α) = Σ ε_i g_oi(q(t+h)), or a penalty where the predicted motion
breaks a constraint or a joint limit.
"""

from __future__ import annotations

import numpy as np

from softprio.robot import Robot
from softprio.scene import Scene


class Forecast:
    """Predicts q(t+h) from α with the controller's own kinematic model and scores it.

    At acceleration level the command U α is held for h: q⁺ = q + q̇h + ½Uαh², q̇⁺ = q̇ + Uαh;
    at velocity level q⁺ = q + Uαh. Targets and obstacles move on at their measured velocity.
    """

    def __init__(self, controller, penalty: float = 1000.0) -> None:
        self.controller = controller
        self.penalty = float(penalty)
        robot = controller.robot
        # A second Robot on the same model, tracking the same frames in the same slots, so
        # the objectives' and constraints' frame slots are valid on it too.
        self.robot = Robot(robot.model, robot.name, robot.limits.a_max)
        for frame in robot.tracked_frames:
            self.robot.track(frame)
        self.evaluations = 0

    def prepare(self, q: np.ndarray, v: np.ndarray, columns: np.ndarray, scene: Scene) -> None:
        """Set the tick's state, command columns and measured scene."""
        self.q, self.v, self.U, self.scene = q.copy(), v.copy(), columns.copy(), scene

    def _scene_at(self, h: float) -> Scene:
        s = self.scene
        return Scene(
            {k: (p + vel * h, vel) for k, (p, vel) in s.targets.items()},
            {k: (p + vel * h, vel) for k, (p, vel) in s.obstacles.items()},
        )

    def __call__(self, alpha: np.ndarray, horizon: float) -> float:
        """φ(α) over the horizon h [s], or the penalty if the prediction violates something."""
        self.evaluations += 1
        ctrl, lim = self.controller, self.robot.limits
        cmd = self.U @ alpha
        robot = self.robot
        if ctrl.motion_level == "acceleration":
            q1 = robot.integrate(self.q, self.v * horizon + 0.5 * cmd * horizon**2)
            v1 = self.v + cmd * horizon
            acc = cmd
        else:
            q1, v1 = robot.integrate(self.q, cmd * horizon), cmd
            acc = (cmd - self.v) / ctrl.dt
        p1 = robot.joint_positions(q1)
        if (
            np.any(p1 < lim.q_min) or np.any(p1 > lim.q_max) or np.any(np.abs(v1) > lim.v_max)
            or np.any(np.abs(acc) > lim.a_max)
        ):  # fmt: skip
            return self.penalty
        self.robot.update(q1, v1)
        scene = self._scene_at(horizon)
        for c in ctrl.constraints:
            if c.margin(c.function.evaluate(self.robot, scene).value) < c.inflation:
                return self.penalty
        return float(sum(o.cost(o.function.evaluate(self.robot, scene).value) for o in ctrl.objectives))
