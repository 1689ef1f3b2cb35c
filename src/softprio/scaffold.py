"""A runnable starter scenario for any fixed-base robot (``softprio new ROBOT``): a dexterous start,
a reachable goal, a ball on the tool's way, the tool point and every collision mesh protected,
every tuning setting left to the scenario's preset; run once before it is handed out."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import yaml

from softprio.errors import SoftprioError, StartStateError
from softprio.robot import Robot

#: Kept from the ball's centre by the tool point and every mesh [m].
SAFETY_DISTANCE = 0.1
#: Straight tool path between start and goal [m].
PATH = (0.25, 0.6)


def _dexterity(robot: Robot, q: np.ndarray, frame_id: int) -> float:
    """Smallest singular value of the frame's position Jacobian [m/rad]: 0 at a singularity."""
    model, data = robot.model, robot.model.createData()
    J = pin.computeFrameJacobian(model, data, q, frame_id, pin.LOCAL_WORLD_ALIGNED)[:3]
    return float(np.linalg.svd(J, compute_uv=False)[-1])


def _tool(robot: Robot, q: np.ndarray, frame: str) -> np.ndarray:
    return robot.frame_placement(q, frame).translation


def starter_scenario(name: str, frame: str | None = None, seed: int = 0, tries: int = 12) -> tuple[dict, dict]:
    """(scenario as a dict, what its check run gave): for robot ``name``, its tool ``frame``
    (default: the last frame) reaching a goal 0.25-0.6 m away past a ball, checked by running it:
    it reaches the goal (≤ 5 mm) with nothing closer than 1 mm inside a safety distance. Raises
    :class:`SoftprioError` for a robot it cannot serve (a floating base, no joints) or when no
    try passes."""
    from softprio.robot_info import describe
    from softprio.runs import run_episode
    from softprio.scenario.load import validate

    robot = Robot.from_name(name)
    if robot.nq != robot.nv or robot.nv == 0 or robot.model.joints[1].shortname() == "JointModelFreeFlyer":
        raise SoftprioError(f"softprio new builds scenes for fixed-base arms; {name!r} has nq {robot.nq}, nv "
                            f"{robot.nv} (a floating base: lock it with robot.locked_joints: [root_joint] "
                            "in a scene written by hand)")  # fmt: skip
    frames = describe(robot)["frames"]
    frame = frame or frames[0]
    if not robot.model.existFrame(frame):
        raise SoftprioError(f"robot {name!r} has no frame {frame!r}; frames: {frames}")
    fid = robot.model.getFrameId(frame)
    lim = robot.limits
    lo = np.where(np.isfinite(lim.q_min), lim.q_min, -np.pi)
    hi = np.where(np.isfinite(lim.q_max), lim.q_max, np.pi)
    centre, half = 0.5 * (lo + hi), 0.3 * (hi - lo)
    rng = np.random.default_rng(seed)
    meshes = robot.collision_model is not None and robot.collision_model.ngeoms > 0
    for _ in range(tries):
        starts = centre + rng.uniform(-1.0, 1.0, (60, robot.nv)) * half
        q0 = max(starts, key=lambda q: _dexterity(robot, q, fid))
        goals = np.clip(q0 + rng.uniform(-0.8, 0.8, (60, robot.nv)), lo, hi)
        p0, d0 = _tool(robot, q0, frame), _dexterity(robot, q0, fid)
        fits = [q for q in goals if PATH[0] <= np.linalg.norm(_tool(robot, q, frame) - p0) <= PATH[1]
                and _dexterity(robot, q, fid) > 0.5 * d0]  # fmt: skip
        if not fits:
            continue
        p1 = _tool(robot, fits[0], frame)
        ball = 0.5 * (p0 + p1) + [0.0, 0.0, 0.03]
        scene = _scene(robot, frame, q0, p1, ball, meshes)
        try:
            summary = run_episode(validate(scene, f"starter scene for {name}")).summary
        except StartStateError:
            continue
        error = next(iter(summary["objectives"].values()))["final_error"]
        mesh = summary["mesh"]["min_margin_m"]
        worst = min(summary["min_margin_m"], mesh if mesh is not None else np.inf)
        if error <= 0.005 and worst >= -1e-3:
            return scene, {"final_distance_m": error, "worst_margin_m": worst,
                           "time_to_converge_s": summary["time_to_converge_s"]}  # fmt: skip
    raise SoftprioError(f"no starter scene for {name!r} (frame {frame!r}) reached its goal in {tries} tries; try "
                        "another --seed or --frame")  # fmt: skip


def _scene(robot: Robot, frame: str, q0: np.ndarray, goal: np.ndarray, ball: np.ndarray, meshes: bool) -> dict:
    start = [round(float(x), 4) for x in q0]
    constraints = [{"type": "clearance", "frame": frame, "obstacle": "ball", "safety_distance": SAFETY_DISTANCE}]
    if meshes:
        constraints.append({"type": "collision_clearance", "links": "all", "obstacle": "ball", "measure_from": "centre",
                            "safety_distance": SAFETY_DISTANCE})  # fmt: skip
    return {
        "name": f"{robot.name}-starter",
        "description": f"{robot.name}: {frame} reaches a goal past a ball, the tool point"
                       + (" and every collision mesh" if meshes else "") + " kept 0.1 m from its centre",
        "robot": {"name": robot.name},
        "control": {"duration": 10.0},
        "start": {"q": start},
        "world": {"targets": {"goal": {"motion": {"type": "static", "position": [round(float(x), 4) for x in goal]}}},
                  "obstacles": {"ball": {"radius": 0.05, "motion": {"type": "static",
                                                                    "position": [round(float(x), 4) for x in ball]}}}},
        "tasks": [{"type": "frame_position", "name": "reach", "frame": frame, "target": "goal"},
                  {"type": "posture", "name": "posture", "q": list(start)}],  # a copy: no YAML alias
        "objectives": [{"type": "target_distance", "frame": frame, "target": "goal"}],
        "constraints": constraints,
    }  # fmt: skip


def starter_yaml(scene: dict, check: dict, command: str) -> str:
    """The scene as YAML, headed by how it was made and what its check run gave."""
    ttc = check["time_to_converge_s"]
    converged = f"{ttc:.2f} s" if ttc is not None else "the end"
    header = (f"# Written by `{command}`: a starter scene, every tuning setting left to the improved preset.\n"
              f"# Checked before it was written: {check['final_distance_m'] * 1000:.1f} mm from the goal, worst "
              f"margin {check['worst_margin_m'] * 1000:+.1f} mm, converged at {converged}.\n"
              "# Edit the goal, the ball and the tasks to taste.\n")  # fmt: skip
    return header + yaml.safe_dump(scene, sort_keys=False, default_flow_style=None, width=110)
