"""Watch a run live: the robot, the ball, the goal and the task weights α in the browser while
the real-time loop drives softprio's own plant (open the printed address).

    python examples/live_view.py [PORT]
"""

import sys

from softprio.connection import PlantConnection
from softprio.live import for_episode
from softprio.realtime import LoopSettings, run_on_robot
from softprio.scenario import build_episode, load_scenario

scenario = load_scenario("paper-static-improved", ["control.duration=4.0"])
episode = build_episode(scenario)
view = for_episode(episode, int(sys.argv[1]) if len(sys.argv) > 1 else 8080)
print(f"live view: {view.url}", flush=True)
try:
    robot = PlantConnection(episode.plant, episode.robot, episode.controller.level)
    result = run_on_robot(scenario, robot, LoopSettings(), live=view)  # at wall-clock rate: 4 s
finally:
    view.close()
live = result.summary["live"]
print(f"{live['frames_sent']} frames drawn, {live['frames_dropped']} dropped while the viewer was busy; "
      f"{result.summary['loop']['deadline_misses']} deadline misses")
