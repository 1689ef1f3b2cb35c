"""A target you move from your own loop: the controller reads it from the scene you pass each tick.

    python examples/moving_target.py
"""

import numpy as np

from softprio import Robot, SoftPriorityController, sim, tasks
from softprio import objectives as g
from softprio.scene import Scene
from softprio.tuners import QPTuner

robot = Robot.from_name("ur5")
q = np.array([-2.8, -2.0, -1.15, 0.0, 0.0, 0.0])  # [rad]
reach = tasks.FramePositionTask("reach", "tool0", "goal", kp=25, kd=10)
posture = tasks.PostureTask("posture", q.copy(), kp=25, kd=10)
centre = np.array([0.55, -0.35, 0.2])
ctrl = SoftPriorityController(robot, [reach, posture], [g.Objective(g.TargetDistance("tool0", "goal"))], [],
                              QPTuner(smoothing=10.0, smoothing_rule="relative"), dt=0.01)  # ticks compiled
plant = sim.KinematicPlant(q, np.zeros(6), 0.01, "acceleration")
for k in range(600):  # 6 s at 100 Hz; the goal circles at 0.05 m/s
    t = 0.01 * k
    goal = centre + 0.08 * np.array([np.cos(0.6 * t), np.sin(0.6 * t), 0.0])
    velocity = 0.08 * 0.6 * np.array([-np.sin(0.6 * t), np.cos(0.6 * t), 0.0])
    out = ctrl.tick(plant.q, plant.v, Scene(targets={"goal": (goal, velocity)}))
    plant.step(out.command)
print(f"tool {out.objective_errors[0] * 1000:.1f} mm from the moving goal after 6 s; weights {out.alpha.round(2)}; "
      f"{ctrl.implementation} tick")
