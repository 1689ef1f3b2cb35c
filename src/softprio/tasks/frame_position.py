"""Frame position task: bring a frame's origin to a (possibly moving) target."""

from __future__ import annotations

from softprio.robot import Robot
from softprio.scene import Scene
from softprio.tasks.base import DEFAULT_DAMPING, Task, TaskTerms


class FramePositionTask(Task):
    """e = p − p* [m], with p the frame origin and p* a scene target (world frame).

    J is the linear part of the LOCAL_WORLD_ALIGNED frame Jacobian; ∂e/∂t = −ṗ* [m/s].
    """

    def __init__(
        self,
        name: str,
        frame: str,
        target: str,
        kp: float,
        kd: float,
        damping: float = DEFAULT_DAMPING,
    ) -> None:
        super().__init__(name, kp, kd, damping)
        self.frame = frame
        self.target = target

    def bind(self, robot: Robot, scene: Scene) -> None:
        self._bind_frame_and_target(robot, scene, self.frame, self.target)

    def terms(self, robot: Robot, scene: Scene) -> TaskTerms:
        k = self._k
        p_star, v_star = scene.targets[self.target]
        return TaskTerms(robot.position[k] - p_star, robot.jacobian[k, :3], robot.drift[k, :3], -v_star)
