"""What a robot model offers a scene (``softprio robot NAME``): joints and their limits, frames,
collision geometry, and where a frame is at a posture — start and goal without outside tools."""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from softprio.errors import UnknownFrameError
from softprio.robot import Robot


def describe(robot: Robot, q: np.ndarray | None = None, frame: str | None = None) -> dict:
    """The robot's joints (position [rad or m], speed [rad/s], acceleration [rad/s²] and effort
    [N·m] limits), its frames (operational and body frames, the last one first: usually the tool),
    its collision geometry count, and with ``q`` (joint positions, nv) the world position [m] and
    rotation of ``frame`` (default: the last frame) at that posture."""
    lim = robot.limits
    joints = [
        {"name": n, "q_min": float(lim.q_min[j]), "q_max": float(lim.q_max[j]), "v_max": float(lim.v_max[j]),
         "a_max": float(lim.a_max[j]), "tau_max": float(lim.tau_max[j])}
        for j, n in enumerate(robot.joint_names)
    ]  # fmt: skip
    kinds = (pin.FrameType.OP_FRAME, pin.FrameType.BODY)
    frames = [f.name for f in robot.model.frames if f.type in kinds][::-1]
    out: dict = {
        "robot": robot.name,
        "nq": robot.nq,
        "nv": robot.nv,
        "joints": joints,
        "frames": frames,
        "collision_geometries": 0 if robot.collision_model is None else int(robot.collision_model.ngeoms),
    }
    if q is not None:
        q = np.asarray(q, dtype=float)
        if q.shape != (robot.nv,):
            raise ValueError(f"--q needs {robot.nv} joint positions for {robot.name!r} ({robot.joint_names}), "
                             f"got {q.size}")  # fmt: skip
        name = frame or frames[0]
        if name not in frames and not robot.model.existFrame(name):
            raise UnknownFrameError(f"robot {robot.name!r} has no frame {name!r}; frames: {frames}")
        placement = robot.frame_placement(robot.configuration(q), name)
        out["posture"] = {"q": q.tolist(), "frame": name, "position": placement.translation.tolist(),
                          "rotation": placement.rotation.tolist(),
                          "rpy": pin.rpy.matrixToRpy(placement.rotation).tolist()}  # fmt: skip
    return out


def text(info: dict) -> str:
    """The description as the command prints it."""
    header = f"{'joint':28s} {'q_min':>9s} {'q_max':>9s} {'v_max':>8s} {'a_max':>7s} {'tau_max':>8s}"
    lines = [f"{info['robot']}: {info['nv']} joints (nq {info['nq']}), {info['collision_geometries']} collision "
             "geometries", "", header]  # fmt: skip
    for j in info["joints"]:
        lines.append(f"{j['name']:28s} {j['q_min']:9.3f} {j['q_max']:9.3f} {j['v_max']:8.3f} {j['a_max']:7.2f} "
                     f"{j['tau_max']:8.2f}")  # fmt: skip
    lines += ["", "frames (tool first): " + ", ".join(info["frames"])]
    if "posture" in info:
        p = info["posture"]
        lines += ["", f"{p['frame']} at q = {np.round(p['q'], 4).tolist()}: position "
                      f"{np.round(p['position'], 4).tolist()} m, rpy {np.round(p['rpy'], 4).tolist()} rad"]  # fmt: skip
    return "\n".join(lines)
