"""Your own task and objective in the compiled tick, each written once as a Numba function.

``PointTask`` and ``PointDistance`` below are softprio's FramePositionTask and TargetDistance
written as user code: a class with ``compiled_form`` (which frame, which target, which numbers)
and a ``@njit`` function with the fixed signature of :mod:`softprio.encoding`. The controller
compiles them into its tick (no Python per tick, no second kinematics pass) and the reference
path runs the same functions, so there is nothing else to write. The script checks that they
give the built-ins' commands.

    python examples/own_task.py
"""

import numpy as np
from numba import njit

from softprio import Robot, SoftPriorityController, sim, tasks
from softprio import objectives as g
from softprio.encoding import USER, CompiledForm
from softprio.scene import Scene
from softprio.tuners import QPTuner


# In a module of your own write @njit(cache=True): compiled once, then loaded from disk. This file
# is both run as a script and loaded by the tests under another name, which Numba's on-disk cache
# cannot tell apart, so it compiles its two functions in each process (well under a second).
@njit
def point_rows(level, q, v, pos, rot, jac, vel, drift, tgt, obs, ints, par, jm, rhs, col):
    """e = p − p* [m] of frame slot ints[1] and target ints[2]: 3 rows of J and the law's rhs."""
    k, target, kp, kd = ints[1], ints[2], par[0], par[1]
    for a in range(3):
        jv = 0.0
        for c in range(v.size):
            jm[a, c] = jac[k, a, c]
            jv += jac[k, a, c] * v[c]
        e = pos[k, a] - tgt[target, a]
        de_dt = -tgt[target, 3 + a]
        rhs[a] = drift[k, a] + kd * (jv + de_dt) + kp * e if level == 0 else kp * e + de_dt
    return 3


class PointTask(tasks.Task):
    """Bring ``frame``'s origin to the scene target ``target`` (world frame)."""

    rows = staticmethod(point_rows)

    def __init__(self, name: str, frame: str, target: str, kp: float, kd: float) -> None:
        super().__init__(name, kp, kd)
        self.frame, self.target = frame, target

    def bind(self, robot: Robot, scene: Scene) -> None:
        robot.track(self.frame)

    def compiled_form(self, slots) -> CompiledForm:
        return CompiledForm(USER, slots.frame(self.frame), slots.target(self.target))


@njit
def distance_value(q, v, pos, rot, jac, vel, tgt, obs, ints, par, grad):
    """g = ‖p − p*‖ [m]; ∂g/∂q into grad; returns (g, ∂g/∂t, reported error)."""
    k, target = ints[1], ints[2]
    d = np.sqrt(np.sum((pos[k] - tgt[target, :3]) ** 2))
    n = (pos[k] - tgt[target, :3]) / d if d > 1e-12 else np.zeros(3)
    for c in range(grad.size):
        grad[c] = n[0] * jac[k, 0, c] + n[1] * jac[k, 1, c] + n[2] * jac[k, 2, c]
    return d, -(n[0] * tgt[target, 3] + n[1] * tgt[target, 4] + n[2] * tgt[target, 5]), d


class PointDistance(g.GlobalFunction):
    """Distance of ``frame``'s origin to the target [m] (lowest value 0: a goal)."""

    kind = "point_distance"
    lowest = 0.0
    value = staticmethod(distance_value)

    def __init__(self, frame: str, target: str) -> None:
        self.frame, self.target, self.name = frame, target, f"point_{frame}_{target}"

    def bind(self, robot: Robot, scene: Scene) -> None:
        robot.track(self.frame)

    def compiled_form(self, slots) -> CompiledForm:
        return CompiledForm(USER, slots.frame(self.frame), slots.target(self.target))


def controller(robot: Robot, q0: np.ndarray, own: bool) -> SoftPriorityController:
    """UR5 reaching with a posture task: with the user's classes, or with the built-ins."""
    kind = PointTask if own else tasks.FramePositionTask
    reach = kind("reach", "tool0", "goal", 25, 10)
    distance = PointDistance("tool0", "goal") if own else g.TargetDistance("tool0", "goal")
    posture = tasks.PostureTask("posture", q0.copy(), kp=25, kd=10)
    return SoftPriorityController(robot, [reach, posture], [g.Objective(distance)], [],
                                  QPTuner(smoothing=10.0, smoothing_rule="relative"), dt=0.01)  # fmt: skip


def main() -> None:
    q0 = np.array([-2.8, -2.0, -1.15, 0.0, 0.0, 0.0])  # [rad]
    scene = Scene(targets={"goal": (np.array([0.55, -0.35, 0.2]), np.zeros(3))})
    mine, builtin = controller(Robot.from_name("ur5"), q0, True), controller(Robot.from_name("ur5"), q0, False)
    plant = sim.KinematicPlant(q0, np.zeros(6), 0.01, "acceleration")
    gap = 0.0
    for _ in range(300):  # 3 s at 100 Hz
        out = mine.tick(plant.q, plant.v, scene)
        gap = max(gap, float(np.abs(out.command - builtin.tick(plant.q, plant.v, scene).command).max()))
        plant.step(out.command)
    print(f"tool {out.objective_errors[0] * 1000:.1f} mm from the goal after 3 s on the {mine.implementation} tick; "
          f"largest difference from the built-ins' command {gap:.1e} rad/s²")  # fmt: skip


if __name__ == "__main__":
    main()
