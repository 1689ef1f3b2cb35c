"""Distance of a frame's pose to an SE(3) target: position and orientation together."""

from __future__ import annotations

from typing import TYPE_CHECKING, Literal

import numpy as np
import pinocchio as pin
from numba import njit

from softprio import so3
from softprio.encoding import CompiledForm, Slots
from softprio.errors import UnknownFrameError
from softprio.objectives.base import Evaluation, GlobalFunction
from softprio.params import LiveParameters
from softprio.robot import Robot
from softprio.scene import Scene

if TYPE_CHECKING:
    from softprio.tasks import FramePoseTask


class PoseDistance(GlobalFunction, LiveParameters):
    """g = ‖p − p*‖ + ρ θ [m] (``form="norm"``) or ½‖p − p*‖² + ½ ρ² θ² [m²]
    (``form="half_squared"``), with p* a scene target, θ = ‖log₃(R R*ᵀ)‖ [rad] the angle from
    the target rotation R* (``target_rotation``, world frame; live) to the frame's, and ρ =
    ``angle_scale`` [m/rad] the length one radian counts for (0.1: a radian weighs as 10 cm).

    ∂g/∂q adds to the position part (as :class:`TargetDistance`) ρ (e/θ)ᵀ Jlog₃ R_eᵀ J_ω (norm)
    or ρ² eᵀ Jlog₃ R_eᵀ J_ω (half-squared), e = log₃(R R*ᵀ); ∂g/∂t is the moving target's. The
    reported error is ‖p − p*‖ + ρ θ [m] in both forms. Lowest value 0, at the target pose.

    One source of truth for a pose: :meth:`follow` a :class:`~softprio.tasks.FramePoseTask` of the
    same frame and target (the controller links them by itself), and the objective's
    ``target_rotation`` is the task's: reading it gives the task's, assigning it sets the task's.
    """

    _rotations = ("target_rotation",)
    kind = "pose_distance"
    lowest = 0.0

    def __init__(
        self,
        frame: str,
        target: str,
        rotation: np.ndarray,
        angle_scale: float = 0.1,
        form: Literal["norm", "half_squared"] = "norm",
        name: str | None = None,
    ) -> None:
        if form not in ("norm", "half_squared"):
            raise ValueError(f"pose_distance form must be 'norm' or 'half_squared', got {form!r}")
        if not (np.isfinite(angle_scale) and angle_scale > 0):
            raise ValueError(f"pose_distance angle_scale must be finite and > 0 m/rad, got {angle_scale}")
        self.name = name or f"pose_{frame}_{target}"
        self.frame, self.target, self.form = frame, target, form
        self.angle_scale = float(angle_scale)
        self._task = None
        self.target_rotation = rotation  # checked as a rotation on every assignment (_rotations)

    @property
    def target_rotation(self) -> np.ndarray:
        """R* (world frame): the followed task's when there is one."""
        return self._task.target_rotation if self._task is not None else self._rotation

    @target_rotation.setter
    def target_rotation(self, value: np.ndarray) -> None:
        if self._task is not None:
            self._task.target_rotation = value
        else:
            self._rotation = value

    def follow(self, task: FramePoseTask) -> None:
        """Take the target rotation from ``task`` (same frame and target) from now on."""
        if (task.frame, task.target) != (self.frame, self.target):
            raise ValueError(f"{self.name}: cannot follow task {task.name!r}: it moves {task.frame!r} to "
                             f"{task.target!r}, this objective {self.frame!r} to {self.target!r}")  # fmt: skip
        self._task = task

    def bind(self, robot: Robot, scene: Scene) -> None:
        self._k = robot.track(self.frame)
        if self.target not in scene.targets:
            raise UnknownFrameError(f"{self.name}: the world has no target {self.target!r}")

    def _parts(self, robot: Robot, scene: Scene) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
        p_star, v_star = scene.targets[self.target]
        diff = robot.position[self._k] - p_star
        r_err = robot.rotation[self._k] @ self.target_rotation.T
        return diff, v_star, r_err, float(np.linalg.norm(pin.log3(r_err)))

    def evaluate(self, robot: Robot, scene: Scene) -> Evaluation:
        diff, v_star, r_err, theta = self._parts(robot, scene)
        e = pin.log3(r_err)
        j_e = pin.Jlog3(r_err) @ r_err.T @ robot.jacobian[self._k, 3:]
        rho = self.angle_scale
        if self.form == "norm":
            d = float(np.linalg.norm(diff))
            dg_dp = diff / d if d > 1e-12 else np.zeros(3)
            dg_de = rho * e / theta if theta > 1e-12 else np.zeros(3)
            value = d + rho * theta
        else:
            dg_dp, dg_de = diff, rho * rho * e
            value = 0.5 * float(diff @ diff) + 0.5 * (rho * theta) ** 2
        gradient = dg_dp @ robot.jacobian[self._k, :3] + dg_de @ j_e
        return Evaluation(value, gradient, -float(dg_dp @ v_star))

    def error(self, robot: Robot, scene: Scene) -> float:
        diff, _, _, theta = self._parts(robot, scene)
        return float(np.linalg.norm(diff)) + self.angle_scale * theta

    def compiled_form(self, slots: Slots) -> CompiledForm:
        floats = np.concatenate([[0.0 if self.form == "norm" else 1.0, self.angle_scale], self.target_rotation.ravel()])
        return CompiledForm(KIND, slots.frame(self.frame), slots.target(self.target), floats=floats)


#: The kernel's dispatch code of :class:`PoseDistance`.
KIND = 5


@njit(cache=True)
def value(q, v, pos, rot, jac, vel, tgt, obs, ints, par, grad):
    """The compiled :class:`PoseDistance`: par = (form: 0 norm, 1 half-squared; ρ [m/rad];
    R* (9, row-major))."""
    nv, k, obj, rho = grad.size, ints[1], ints[2], par[1]
    diff = pos[k] - tgt[obj, :3]
    r_err = rot[k] @ par[2:11].reshape((3, 3)).T
    e = np.zeros(3)
    theta = so3.log3(r_err, e)
    jl = np.zeros((3, 3))
    so3.jlog3(theta, e, jl)
    je = jl @ r_err.T
    d = np.sqrt(diff[0] * diff[0] + diff[1] * diff[1] + diff[2] * diff[2])
    if par[0] == 0.0:
        dg_dp = diff / d if d > 1e-12 else np.zeros(3)
        dg_de = rho * e / theta if theta > 1e-12 else np.zeros(3)
        g = d + rho * theta
    else:
        dg_dp, dg_de = diff, rho * rho * e
        g = 0.5 * (diff[0] * diff[0] + diff[1] * diff[1] + diff[2] * diff[2]) + 0.5 * (rho * theta) ** 2
    w = dg_de @ je  # ∂g/∂ω: dg_deᵀ Jlog₃ R_eᵀ
    for c in range(nv):
        grad[c] = (dg_dp[0] * jac[k, 0, c] + dg_dp[1] * jac[k, 1, c] + dg_dp[2] * jac[k, 2, c]
                   + w[0] * jac[k, 3, c] + w[1] * jac[k, 4, c] + w[2] * jac[k, 5, c])  # fmt: skip
    rate = -(dg_dp[0] * tgt[obj, 3] + dg_dp[1] * tgt[obj, 4] + dg_dp[2] * tgt[obj, 5])
    return g, rate, d + rho * theta
