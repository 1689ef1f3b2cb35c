"""SE(3) frame task: position and orientation of a frame together, in one least-squares column."""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from softprio.robot import Robot
from softprio.scene import Scene
from softprio.tasks.base import DEFAULT_DAMPING, Task, TaskTerms
from softprio.tasks.orientation import orientation_terms


class FramePoseTask(Task):
    """e = (p − p*, log₃(R R*ᵀ)) ∈ ℝ⁶ [m, rad]: the frame origin to a scene target p* and the
    frame's rotation to ``target_rotation`` R* (world frame), solved as one 6-row damped least
    squares, so the two parts share the column instead of competing as two weighted tasks.

    The rows are those of :class:`FramePositionTask` over those of :class:`OrientationTask`
    (same Jacobians, drifts and ∂e/∂t). The target pose is live: the position moves with the
    scene target, and assigning ``target_rotation`` (a 3×3 rotation) takes effect at the next
    tick on both paths (:mod:`softprio.params`); :meth:`set_target_rotation` does the same
    from roll-pitch-yaw.
    """

    _rotations = ("target_rotation",)

    def __init__(
        self,
        name: str,
        frame: str,
        target: str,
        rotation: np.ndarray,
        kp: float,
        kd: float,
        damping: float = DEFAULT_DAMPING,
    ) -> None:
        super().__init__(name, kp, kd, damping)
        self.frame = frame
        self.target = target
        self.target_rotation = rotation  # checked as a rotation on every assignment (_rotations)

    def set_target_rotation(self, roll: float, pitch: float, yaw: float) -> None:
        """R* from roll-pitch-yaw [rad] (world frame, as the scenario's ``rpy``)."""
        self.target_rotation = pin.rpy.rpyToMatrix(roll, pitch, yaw)

    def set_target(self, rotation: np.ndarray | None = None, rpy: tuple[float, float, float] | None = None) -> None:
        """The target orientation, as a 3×3 rotation or roll-pitch-yaw [rad] (world frame); live on
        both tick paths, and followed by a pose objective on the same frame and target. The target
        position is the scene target ``target``: it moves through the measured scene."""
        if (rotation is None) == (rpy is None):
            raise ValueError(f"task {self.name!r}: give set_target a rotation or an rpy, one of them")
        self.target_rotation = rotation if rotation is not None else pin.rpy.rpyToMatrix(*rpy)

    def bind(self, robot: Robot, scene: Scene) -> None:
        self._bind_frame_and_target(robot, scene, self.frame, self.target)

    def terms(self, robot: Robot, scene: Scene) -> TaskTerms:
        k = self._k
        p_star, v_star = scene.targets[self.target]
        o = orientation_terms(robot, k, self.target_rotation)
        return TaskTerms(
            np.concatenate([robot.position[k] - p_star, o.error]),
            np.vstack([robot.jacobian[k, :3], o.jacobian]),
            np.concatenate([robot.drift[k, :3], o.drift]),
            np.concatenate([-v_star, o.error_rate]),
        )
