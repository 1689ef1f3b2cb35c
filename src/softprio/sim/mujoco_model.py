"""MuJoCo models of softprio's robots: the robot's own URDF as MuJoCo reads it (collision meshes
only, fixed links kept as bodies), its extra joints welded where the Pinocchio model locks them,
and obstacle shapes as geoms. The plant (:mod:`softprio.sim.mujoco_plant`) simulates such a
model; the camera (:mod:`softprio.perception.render`) draws one. Frames: MuJoCo's world frame
is the robot's world frame; units m, rad.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from softprio.errors import SoftprioError


def mujoco_module():
    """MuJoCo, or an error naming the extra that installs it (its OpenGL backend is chosen when
    softprio is imported: ``MUJOCO_GL`` defaults to ``egl``, offscreen rendering on the CPU)."""
    try:
        import mujoco
    except ImportError as exc:  # pragma: no cover - depends on the install
        raise SoftprioError(
            "MuJoCo (plant, rendered camera) needs an extra: pip install 'softprio[physics]' or 'softprio[camera]'"
        ) from exc
    return mujoco


def _resolve_package_uri(uri: str, urdf: Path) -> str:
    """A ``package://pkg/rest`` mesh path as an absolute file path, searched upward from the URDF."""
    pkg, _, rest = uri[len("package://") :].partition("/")
    for folder in urdf.resolve().parents:
        for candidate in (folder / rest if folder.name == pkg else None, folder / pkg / rest):
            if candidate is not None and candidate.is_file():
                return str(candidate)
    raise SoftprioError(f"MuJoCo model: cannot find mesh {uri!r} above {urdf}")


def _resolve_or_keep(uri: str, urdf: Path) -> str:
    """The file of a mesh URI; a mesh that cannot be found is kept as is (visual meshes are
    discarded unread; a missing collision mesh then fails in MuJoCo, naming the file)."""
    try:
        return _resolve_package_uri(uri, urdf)
    except SoftprioError:
        return uri


def urdf_for_mujoco(urdf_path: str | Path) -> str:
    """The URDF text with absolute collision mesh paths and MuJoCo's compiler options.

    MuJoCo does not resolve ``package://``; visual meshes (often ``.dae``, which MuJoCo cannot
    read) are discarded, and fixed links stay separate bodies so every frame has a body.
    """
    urdf = Path(urdf_path)
    if not urdf.is_file():
        raise SoftprioError(f"MuJoCo model: URDF file not found: {urdf}")
    text = urdf.read_text()
    text = re.sub(r'filename="(package://[^"]+)"', lambda m: f'filename="{_resolve_or_keep(m.group(1), urdf)}"', text)
    # A relative path is relative to the URDF's folder (franky-sim's fr3.urdf: "meshes/..."); MuJoCo,
    # reading the text, would resolve it against the working directory.
    here = urdf.resolve().parent
    text = re.sub(r'filename="(?!package://|/)([^"]+)"', lambda m: f'filename="{here / m.group(1)}"', text)
    options = '<mujoco><compiler strippath="false" discardvisual="true" fusestatic="false"/></mujoco>'
    text, n = re.subn(r"(<robot\b[^>]*>)", lambda m: m.group(1) + options, text, count=1)
    if n != 1:
        raise SoftprioError(f"MuJoCo model: {urdf} has no <robot> element")
    return text


def obstacle_geom(mujoco, shape):
    """(MuJoCo geom type, size, quat) of an obstacle shape; type None for a point (radius 0)."""
    import pinocchio as pin

    q = pin.Quaternion(shape.matrix)
    quat = [q.w, q.x, q.y, q.z]
    if shape.type == "sphere":
        return (mujoco.mjtGeom.mjGEOM_SPHERE if shape.radius > 0 else None), [shape.radius, 0, 0], quat
    if shape.type == "box":
        return mujoco.mjtGeom.mjGEOM_BOX, [s / 2 for s in shape.size], quat
    if shape.type in ("capsule", "cylinder"):
        kind = mujoco.mjtGeom.mjGEOM_CAPSULE if shape.type == "capsule" else mujoco.mjtGeom.mjGEOM_CYLINDER
        return kind, [shape.radius, shape.length / 2, 0], quat
    return mujoco.mjtGeom.mjGEOM_PLANE, [5.0, 5.0, 0.01], quat


def robot_spec(robot, what: str = "MuJoCo model"):
    """The ``MjSpec`` of ``robot`` (a :class:`~softprio.robot.Robot` loaded from a URDF file):
    its joints those of the Pinocchio model, the URDF's other joints welded at their locked values;
    errors start with ``what``."""
    mujoco = mujoco_module()
    if robot.urdf_path is None:
        raise SoftprioError(f"{what}: robot {robot.name!r} was not loaded from a URDF file (an MJCF file or "
                            "URDF text): give robot.urdf a file")  # fmt: skip
    spec = mujoco.MjSpec.from_string(urdf_for_mujoco(robot.urdf_path))
    mj_joints = {j.name: j for j in spec.joints}
    missing = [n for n in robot.joint_names if n not in mj_joints]
    extra = [n for n in mj_joints if n not in robot.joint_names]
    unlockable = [n for n in extra if robot.locked_joints.get(n) is None]
    if missing or unlockable:
        raise SoftprioError(f"{what}: joints differ from the Pinocchio model (missing {missing}, extra {unlockable})")
    for name in extra:
        lock_joint(spec, mj_joints[name], robot.locked_joints[name])
    return spec


def lock_joint(spec, joint, value: float) -> None:
    """Weld a hinge or slide joint at ``value`` [rad or m]: move its body as the joint would
    (about / along its axis through its anchor) and delete it, with the equalities (URDF
    mimic joints) that refer to it."""
    mujoco = mujoco_module()
    body, axis = joint.parent, np.asarray(joint.axis, dtype=float)
    axis = axis / np.linalg.norm(axis)
    rot = np.zeros(9)
    mujoco.mju_quat2Mat(rot, np.asarray(body.quat, dtype=float))
    rot = rot.reshape(3, 3)
    if joint.type == mujoco.mjtJoint.mjJNT_HINGE:
        turn = np.zeros(4)
        mujoco.mju_axisAngle2Quat(turn, axis, value)
        anchor = np.asarray(joint.pos, dtype=float)
        turn_mat = np.zeros(9)
        mujoco.mju_quat2Mat(turn_mat, turn)
        body.pos = np.asarray(body.pos) + rot @ (anchor - turn_mat.reshape(3, 3) @ anchor)
        quat = np.zeros(4)
        mujoco.mju_mulQuat(quat, np.asarray(body.quat, dtype=float), turn)
        body.quat = quat
    elif joint.type == mujoco.mjtJoint.mjJNT_SLIDE:
        body.pos = np.asarray(body.pos) + rot @ (axis * value)
    else:
        raise SoftprioError(f"MuJoCo model: cannot lock joint {joint.name!r} of type {joint.type}")
    for eq in list(spec.equalities):
        if joint.name in (eq.name1, eq.name2):
            spec.delete(eq)
    spec.delete(joint)
