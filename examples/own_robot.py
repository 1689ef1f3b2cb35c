"""Your own robot from its URDF file: load it, write a starter scene for it, run the scene.

    python examples/own_robot.py [URDF MESH_DIR]

MESH_DIR is the folder ``package://`` mesh paths are found in. Without arguments it uses the
UR10's URDF that example-robot-data installs (its meshes: package://example-robot-data/...).
"""

import sys
from pathlib import Path

from softprio import Robot
from softprio.robot_info import describe
from softprio.runs import run_episode
from softprio.scaffold import starter_scenario
from softprio.scenario.load import validate

if len(sys.argv) > 2:
    urdf, mesh_dir = sys.argv[1], sys.argv[2]
else:
    urdf = Robot.from_name("ur10").urdf_path
    mesh_dir = str(Path(urdf).resolve().parents[4])  # .../share, which holds example-robot-data/
robot = Robot.from_urdf(urdf, mesh_dir)
info = describe(robot)
print(f"{robot.name}: {robot.nv} joints {robot.joint_names}; tool frame candidates {info['frames'][:3]}")

# A starter scene (dexterous start, reachable goal, a ball on the way, every mesh protected) for a
# robot by name; for a file, point the scene's robot at it instead.
scene, check = starter_scenario("ur10")
scene["robot"] = {"urdf": str(urdf), "mesh_dir": mesh_dir}
summary = run_episode(validate(scene, "own robot")).summary
error = next(iter(summary["objectives"].values()))["final_error"]
print(f"reached {error * 1000:.1f} mm from the goal, worst margin {summary['min_margin_m'] * 1000:+.1f} mm, "
      f"converged at {summary['time_to_converge_s']} s")
