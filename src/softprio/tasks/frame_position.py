"""Frame position task: bring a frame's origin to a (possibly moving) target."""

from __future__ import annotations

from numba import njit

from softprio.encoding import CompiledForm, Slots
from softprio.robot import Robot
from softprio.scene import Scene
from softprio.tasks.base import DEFAULT_DAMPING, Task, TaskTerms


class FramePositionTask(Task):
    """e = p − p* [m], with p the frame origin and p* a scene target (world frame).

    J is the linear part of the LOCAL_WORLD_ALIGNED frame Jacobian; ∂e/∂t = −ṗ* [m/s].
    """

    slides = True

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

    def compiled_form(self, slots: Slots) -> CompiledForm:
        return CompiledForm(KIND, slots.frame(self.frame), slots.target(self.target))


#: The kernel's dispatch code of :class:`FramePositionTask`.
KIND = 0


@njit(cache=True)
def position_rows(level, kp, kd, k, obj, v, pos, jac, drift, tgt, jm, rhs):
    """J and the right-hand side of e = p − p* (3 rows), into jm[:3], rhs[:3]."""
    nv = v.size
    for a in range(3):
        for c in range(nv):
            jm[a, c] = jac[k, a, c]
        e = pos[k, a] - tgt[obj, a]
        de_dt = -tgt[obj, 3 + a]
        if level == 0:
            jv = 0.0
            for c in range(nv):
                jv += jac[k, a, c] * v[c]
            rhs[a] = drift[k, a] + kd * (jv + de_dt) + kp * e
        else:
            rhs[a] = kp * e + de_dt


@njit(cache=True)
def rows(level, q, v, pos, rot, jac, vel, drift, tgt, obs, ints, par, jm, rhs, col):
    """The compiled rows of :class:`FramePositionTask` (signature: :mod:`softprio.encoding`)."""
    position_rows(level, par[0], par[1], ints[1], ints[2], v, pos, jac, drift, tgt, jm, rhs)
    return 3
