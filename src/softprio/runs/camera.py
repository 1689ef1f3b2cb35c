"""An episode's camera, in the loop: the blind policy applied before each tick, the arm held
(braked to rest) while an obstacle has gone unseen too long, and what to record and report."""

from __future__ import annotations

import dataclasses

import numpy as np

from softprio.limits import brake_step


class CameraRun:
    """Per-tick camera work of one episode (``extra`` gets the recorded columns' shapes)."""

    def __init__(self, ep, extra: dict[str, tuple[int, ...]]) -> None:
        from softprio.perception.setup import blind_guard

        self.ep, self.sensor = ep, ep.sensor
        self.guard = blind_guard(ep.scenario, ep.controller)
        self.dt, self.level = ep.controller.dt, ep.controller.level
        self.a_max = ep.robot.limits.a_max
        self.hold = False
        self.age = 0.0
        extra |= {"camera_age": (), "camera_hold": (), "camera_inflation": ()}

    def before_tick(self, t: float, q: np.ndarray, scene) -> None:
        """Apply the blind policy to the scene the controller is about to see at time t [s]."""
        ages = self.sensor.ages(t)
        self.age = max(ages.values(), default=0.0)
        self.hold = self.guard.update(ages)
        robot = self.ep.robot
        self.guard.stop_targets(scene, ages, lambda frame: np.asarray(robot.frame_placement(q, frame).translation),
                                self.hold)  # fmt: skip

    @property
    def braking(self) -> bool:
        """The arm holds in ``brake`` mode: the command must be a braking period."""
        return self.hold and self.guard.policy.hold == "brake"

    def after_tick(self, out, q: np.ndarray, v: np.ndarray):
        """The tick's output; its command replaced by one braking period while the arm holds in
        ``brake`` mode."""
        if not self.braking:
            return out
        v_new = brake_step(v, self.a_max, self.dt)
        a = (v_new - v) / self.dt
        if self.level == "velocity":
            command = v_new
        elif self.level == "acceleration":
            command = a
        else:
            robot = self.ep.robot
            robot.update(q, v)
            command = robot.inverse_dynamics(a)
        return dataclasses.replace(out, command=command)

    def values(self) -> dict[str, float]:
        return {"camera_age": self.age, "camera_hold": float(self.hold),
                "camera_inflation": max(self.guard.extra.values(), default=0.0)}  # fmt: skip

    def summary(self) -> dict:
        return {**self.sensor.summary(), **self.guard.summary()}
