"""SE(3) frame task: position and orientation of a frame together, in one least-squares column."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
from numba import njit

from softprio.encoding import CompiledForm, Slots
from softprio.robot import Robot
from softprio.scene import Scene
from softprio.tasks.base import DEFAULT_DAMPING, Task, TaskTerms
from softprio.tasks.frame_position import position_rows
from softprio.tasks.orientation import orientation_rows, orientation_terms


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

    slides = True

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
        #: A position [m] set by :meth:`set_target` that holds the scene target there (None: the scene's).
        self.target_position: np.ndarray | None = None

    def set_target_rotation(self, roll: float, pitch: float, yaw: float) -> None:
        """R* from roll-pitch-yaw [rad] (world frame, as the scenario's ``rpy``)."""
        self.target_rotation = pin.rpy.rpyToMatrix(roll, pitch, yaw)

    def set_target(
        self,
        pose: pin.SE3 | None = None,
        position: np.ndarray | None = None,
        rotation: np.ndarray | None = None,
        rpy: tuple[float, float, float] | None = None,
    ) -> None:
        """A new target pose, world frame: an SE(3) ``pose``, or a ``position`` [m] and/or an
        orientation (a 3×3 ``rotation`` or ``rpy`` [rad]). Live on both tick paths. A position
        holds the scene target ``target`` there (at rest) for every consumer of that target, a
        pose objective included, until :meth:`release_target`; without one, the target moves
        through the measured scene. A pose objective on the same frame and target follows the
        orientation."""
        if pose is not None:
            if position is not None or rotation is not None or rpy is not None:
                raise ValueError(f"task {self.name!r}: give set_target a pose, or its parts, not both")
            position, rotation = pose.translation, pose.rotation
        if rotation is not None and rpy is not None:
            raise ValueError(f"task {self.name!r}: give set_target a rotation or an rpy, not both")
        if position is None and rotation is None and rpy is None:
            raise ValueError(f"task {self.name!r}: set_target needs a pose, a position or an orientation")
        if rotation is not None or rpy is not None:
            self.target_rotation = rotation if rotation is not None else pin.rpy.rpyToMatrix(*rpy)
        if position is not None:
            p = np.asarray(position, dtype=float)
            if p.shape != (3,) or not np.isfinite(p).all():
                raise ValueError(f"task {self.name!r}: a target position is 3 finite numbers [m], got {position!r}")
            self.target_position = p

    def release_target(self) -> None:
        """Let the target position follow the measured scene again."""
        self.target_position = None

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

    def compiled_form(self, slots: Slots) -> CompiledForm:
        return CompiledForm(KIND, slots.frame(self.frame), slots.target(self.target),
                            floats=self.target_rotation.ravel())  # fmt: skip


#: The kernel's dispatch code of :class:`FramePoseTask`.
KIND = 7


@njit(cache=True)
def rows(level, q, v, pos, rot, jac, vel, drift, tgt, obs, ints, par, jm, rhs, col):
    """The compiled rows of :class:`FramePoseTask`: the position rows over the orientation rows
    (one 6-row least squares); par = (head, R* (9, row-major))."""
    kp, kd, k = par[0], par[1], ints[1]
    position_rows(level, kp, kd, k, ints[2], v, pos, jac, drift, tgt, jm, rhs)
    orientation_rows(level, kd, kp, rot[k], par[5:14], jac[k], drift[k], v, jm[3:], rhs[3:])
    return 6
