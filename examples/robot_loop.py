"""The real-time loop without a robot: a scene's controller driving softprio's own plant at
wall-clock rate, with deadlines and the safe stop, as it would drive a Franka or a UR.

    python examples/robot_loop.py
"""

from softprio.connection import PlantConnection
from softprio.realtime import LoopSettings, run_on_robot
from softprio.scenario import build_episode, load_scenario

scenario = load_scenario("paper-static-improved", ["control.duration=2.0"])
episode = build_episode(scenario)
robot = PlantConnection(episode.plant, episode.robot, episode.controller.level)
result = run_on_robot(scenario, robot, LoopSettings())  # paced at 1 / control.dt = 100 Hz
loop = result.summary["loop"]
print(f"{loop['ticks']} ticks at {loop['rate_hz']:.0f} Hz, {loop['deadline_misses']} deadline misses, "
      f"jitter p99 {loop['jitter_us']['p99']:.0f} µs; fault: {result.summary['fault']}")
