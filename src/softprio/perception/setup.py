"""The camera of a scenario file (``sensor.camera``) as objects: intrinsics, mount, bindings,
the blind policy, and the sensor itself."""

from __future__ import annotations

import numpy as np

from softprio.errors import ScenarioError
from softprio.perception.camera import CameraIntrinsics, CameraMount, look_at
from softprio.perception.tracker import MarkerBinding, upright_rotation


def intrinsics_from_spec(spec) -> CameraIntrinsics:
    if spec.fovy is not None:
        return CameraIntrinsics.from_fovy(spec.width, spec.height, spec.fovy)
    return CameraIntrinsics(spec.width, spec.height, spec.fx, spec.fy, spec.cx, spec.cy,
                            tuple(spec.distortion) or (0.0, 0.0, 0.0, 0.0, 0.0))  # fmt: skip


def mount_from_spec(spec) -> CameraMount:
    position = np.asarray(spec.position, dtype=float)
    try:
        if spec.look_at is not None:
            rotation = look_at(position, np.asarray(spec.look_at, dtype=float), np.asarray(spec.up, dtype=float))
        else:
            rotation = np.asarray(spec.rotation, dtype=float)
        return CameraMount(position, rotation, spec.parent)
    except ValueError as exc:
        raise ScenarioError(f"field 'sensor.camera.mount': {exc}") from exc


def bindings_from_spec(specs) -> list[MarkerBinding]:
    return [MarkerBinding(m.id, m.obstacle or m.target, "obstacle" if m.obstacle else "target", m.size,
                          np.asarray(m.offset, dtype=float), m.max_speed,
                          None if m.facing is None else upright_rotation(np.asarray(m.facing, dtype=float)))
            for m in specs]  # fmt: skip


def chasers(scenario) -> dict[str, str | None]:
    """Per target, the frame of the first position or pose task that chases it (None: none)."""
    out: dict[str, str | None] = {}
    for task in scenario.tasks:
        if getattr(task, "type", None) in ("frame_position", "pose"):
            out.setdefault(task.target, task.frame)
    return out


def camera_sensor(scenario, world, robot):
    """The scenario's camera sensor (:class:`~softprio.perception.camera_sensor.CameraSceneSensor`)."""
    from softprio.perception.camera_sensor import CameraSceneSensor

    s, cam = scenario.sensor, scenario.sensor.camera
    if cam.mount.parent != "world":
        try:
            robot.frame_id(cam.mount.parent)
        except Exception as exc:
            raise ScenarioError(f"field 'sensor.camera.mount.parent': {exc}") from exc
    simulated = scenario.connection.type == "simulation"
    if cam.source == "device" and simulated:
        raise ScenarioError(
            "field 'sensor.camera.source': a live device needs a real-time connection "
            "(connection.type plant, franka or ur); a simulation runs faster than a camera"
        )
    return CameraSceneSensor(world, robot, intrinsics_from_spec(cam.intrinsics), mount_from_spec(cam.mount),
                             bindings_from_spec(cam.markers), s.rate, s.latency, s.estimator, s.window,
                             cam.dictionary, cam.max_reprojection_px, frame_source(cam),
                             wait=simulated, q0=robot.configuration(scenario.start.q))  # fmt: skip


def frame_source(cam):
    """``"render"`` or the frame source a camera block names."""
    from softprio.perception import sources

    if cam.source == "render":
        return "render"
    try:
        if cam.source == "folder":
            return sources.ImageFolderSource(cam.path)
        if cam.source == "video":
            return sources.VideoFileSource(cam.path, cam.timestamps)
        return sources.DeviceSource(cam.device)
    except Exception as exc:
        raise ScenarioError(f"field 'sensor.camera': {exc}") from exc


def blind_guard(scenario, controller):
    """The guard applying the camera's blind policy to the controller's constraints."""
    from softprio.perception.blind import BlindGuard, BlindPolicy

    cam = scenario.sensor.camera
    b = cam.blind
    try:
        policy = BlindPolicy(b.hold_age, b.stop_age, b.target_stop_age, b.step, b.hold)
    except ValueError as exc:
        raise ScenarioError(f"field 'sensor.camera.blind': {exc}") from exc
    return BlindGuard(controller.constraints, bindings_from_spec(cam.markers), chasers(scenario), policy)
