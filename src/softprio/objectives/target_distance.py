"""Distance of a frame's origin to a scene target."""

from __future__ import annotations

from typing import Literal

import numpy as np

from softprio.errors import UnknownFrameError
from softprio.objectives.base import Evaluation, GlobalFunction
from softprio.robot import Robot
from softprio.scene import Scene


class TargetDistance(GlobalFunction):
    """g = ‖p − p*‖ [m] (``form="norm"``, the paper's eq. 16) or ½‖p − p*‖² [m²]
    (``form="half_squared"``).

    The norm's gradient keeps unit length up to the target, so near it the position term
    dominates every other objective; the half-squared form fades out as the error does.
    ∂g/∂t = −(∂g/∂p) ṗ* for a moving target.
    """

    kind = "target_distance"
    lowest = 0.0

    def __init__(
        self,
        frame: str,
        target: str,
        form: Literal["norm", "half_squared"] = "norm",
        name: str | None = None,
    ) -> None:
        if form not in ("norm", "half_squared"):
            raise ValueError(f"target_distance form must be 'norm' or 'half_squared', got {form!r}")
        self.frame = frame
        self.target = target
        self.form = form
        self.name = name or f"distance_{frame}_{target}"

    def bind(self, robot: Robot, scene: Scene) -> None:
        self._k = robot.track(self.frame)
        if self.target not in scene.targets:
            raise UnknownFrameError(f"{self.name}: the world has no target {self.target!r}")

    def evaluate(self, robot: Robot, scene: Scene) -> Evaluation:
        p_star, v_star = scene.targets[self.target]
        diff = robot.position[self._k] - p_star
        if self.form == "norm":
            d = float(np.linalg.norm(diff))
            dg_dp = diff / d if d > 1e-12 else np.zeros(3)
            value = d
        else:
            dg_dp = diff
            value = 0.5 * float(diff @ diff)
        return Evaluation(value, dg_dp @ robot.jacobian[self._k, :3], -float(dg_dp @ v_star))

    def error(self, robot: Robot, scene: Scene) -> float:
        return float(np.linalg.norm(robot.position[self._k] - scene.targets[self.target][0]))
