"""Distance of a frame's origin to a scene target."""

from __future__ import annotations

from typing import Literal

import numpy as np
from numba import njit

from softprio.encoding import CompiledForm, Slots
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

    def compiled_form(self, slots: Slots) -> CompiledForm:
        return CompiledForm(KIND, slots.frame(self.frame), slots.target(self.target),
                            floats=(0.0 if self.form == "norm" else 1.0,))  # fmt: skip


#: The kernel's dispatch code of :class:`TargetDistance`.
KIND = 0


@njit(cache=True)
def value(q, v, pos, rot, jac, vel, tgt, obs, ints, par, grad):
    """The compiled :class:`TargetDistance` (signature: :mod:`softprio.encoding`); par = (form:
    0 norm, 1 half-squared)."""
    nv, k, obj = grad.size, ints[1], ints[2]
    dx = pos[k, 0] - tgt[obj, 0]
    dy = pos[k, 1] - tgt[obj, 1]
    dz = pos[k, 2] - tgt[obj, 2]
    d = np.sqrt(dx * dx + dy * dy + dz * dz)
    if par[0] == 0.0:
        s = 1.0 / d if d > 1e-12 else 0.0
        g = d
    else:
        s = 1.0
        g = 0.5 * d * d
    gx, gy, gz = dx * s, dy * s, dz * s
    rate = -(gx * tgt[obj, 3] + gy * tgt[obj, 4] + gz * tgt[obj, 5])
    for c in range(nv):
        grad[c] = gx * jac[k, 0, c] + gy * jac[k, 1, c] + gz * jac[k, 2, c]
    return g, rate, d
