"""Rendered camera frames: the robot, the obstacles and printed plates (markers, calibration
boards) drawn by MuJoCo offscreen (``MUJOCO_GL=egl`` renders on the CPU without a display).

A plate's frame is its printed image's: origin at the image's centre, x to the image's right,
y to its top, z out of the printed face; a plate pose is that frame's (rotation world ← plate,
position [m]). The robot is drawn from its collision meshes (MuJoCo reads no ``.dae`` visual
mesh), which is what it hides a marker with.
"""

from __future__ import annotations

import os
import threading
from dataclasses import dataclass

import numpy as np

from softprio.errors import SoftprioError
from softprio.perception.camera import CameraIntrinsics

#: MuJoCo's camera looks along its −z with y up; OpenCV's optical frame along +z with y down.
_OPTICAL_TO_MUJOCO = np.diag([1.0, -1.0, -1.0])


@dataclass(frozen=True)
class Plate:
    """A flat printed image (grey uint8, H×W) of ``width`` [m] (its height follows the image's
    aspect), ``thickness`` [m] thick, white on its back."""

    name: str
    image: np.ndarray
    width: float
    thickness: float = 0.003

    @property
    def height(self) -> float:
        return self.width * self.image.shape[0] / self.image.shape[1]


def _quat(rot: np.ndarray) -> np.ndarray:
    import mujoco

    q = np.zeros(4)
    mujoco.mju_mat2Quat(q, np.ascontiguousarray(rot, dtype=float).ravel())
    return q


class CameraRenderer:
    """Draws frames of one scene: ``plates`` and, optionally, ``robot`` (a
    :class:`~softprio.robot.Robot` loaded from a URDF file) and ``obstacles`` (name → shape).

    The OpenGL context belongs to the thread that renders first; rendering from another
    thread afterwards is refused (a context cannot be shared between threads).
    """

    def __init__(
        self,
        intrinsics: CameraIntrinsics,
        plates: list[Plate],
        robot=None,
        obstacles: dict | None = None,
    ) -> None:
        os.environ.setdefault("MUJOCO_GL", "egl")
        try:
            import mujoco
        except ImportError as exc:  # pragma: no cover - depends on the installation
            raise SoftprioError("rendered camera frames need MuJoCo: pip install 'softprio[camera]'") from exc
        k = intrinsics
        centred = abs(k.cx - (k.width - 1) / 2) < 1e-6 and abs(k.cy - (k.height - 1) / 2) < 1e-6
        if abs(k.fx - k.fy) > 1e-6 * k.fx or not centred:
            raise SoftprioError("rendered camera: MuJoCo draws square pixels with the principal point at the "
                                "image centre; give intrinsics made by CameraIntrinsics.from_fovy")  # fmt: skip
        if any(d != 0 for d in k.distortion):
            raise SoftprioError("rendered camera: MuJoCo draws without lens distortion; give zero distortion")
        self._mj, self.intrinsics = mujoco, intrinsics
        from softprio.sim.mujoco_model import obstacle_geom, robot_spec

        if robot is not None:
            spec = robot_spec(robot, "rendered camera")
        else:
            spec = mujoco.MjSpec()
        # Visual-only geoms (no contacts) are what MuJoCo's discardvisual drops: keep the plates.
        spec.compiler.discardvisual = False
        spec.visual.global_.offwidth = max(k.width, 640)
        spec.visual.global_.offheight = max(k.height, 480)
        spec.visual.headlight.ambient = [0.5, 0.5, 0.5]
        spec.visual.headlight.diffuse = [0.5, 0.5, 0.5]
        spec.worldbody.add_light(pos=[0.0, 0.0, 3.0], dir=[0.0, 0.0, -1.0], diffuse=[0.4, 0.4, 0.4])
        for geom in spec.geoms:
            geom.rgba = [0.55, 0.58, 0.62, 1.0]
        self.plates = {p.name: p for p in plates}
        for plate in plates:
            img = np.asarray(plate.image)
            if img.dtype != np.uint8 or img.ndim != 2:
                raise SoftprioError(f"plate {plate.name!r}: the image must be grey uint8 (H×W)")
            rgb = np.ascontiguousarray(np.repeat(img[:, :, None], 3, axis=2))
            tex = spec.add_texture(name=f"plate/{plate.name}", type=mujoco.mjtTexture.mjTEXTURE_2D,
                                   width=img.shape[1], height=img.shape[0], nchannel=3)  # fmt: skip
            tex.data = rgb.tobytes()
            mat = spec.add_material(name=f"plate/{plate.name}")
            mat.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = f"plate/{plate.name}"
            body = spec.worldbody.add_body(name=f"plate/{plate.name}", mocap=True)
            half = [plate.width / 2, plate.height / 2, plate.thickness / 2]
            # The printed face is the box's +z face; the box's centre sits behind it.
            body.add_geom(type=mujoco.mjtGeom.mjGEOM_BOX, size=half, pos=[0.0, 0.0, -plate.thickness / 2],
                          material=f"plate/{plate.name}", contype=0, conaffinity=0)  # fmt: skip
        self.obstacles = dict(obstacles or {})
        for name, shape in self.obstacles.items():
            kind, size, quat = obstacle_geom(mujoco, shape)
            body = spec.worldbody.add_body(name=f"obstacle/{name}", mocap=True)
            if kind is not None:
                body.add_geom(type=kind, size=size, quat=quat, rgba=[0.85, 0.25, 0.2, 1.0], contype=0, conaffinity=0)
        cam_body = spec.worldbody.add_body(name="softprio/camera", mocap=True)
        cam_body.add_camera(name="softprio/camera", fovy=intrinsics.fovy_deg)
        self.model = spec.compile()
        self.data = mujoco.MjData(self.model)
        m = self.model
        self._plate_mocap = {n: m.body_mocapid[m.body(f"plate/{n}").id] for n in self.plates}
        self._obstacle_mocap = {n: m.body_mocapid[m.body(f"obstacle/{n}").id] for n in self.obstacles}
        self._camera_mocap = m.body_mocapid[m.body("softprio/camera").id]
        self._robot = robot
        if robot is not None:
            self._qadr = np.array([m.jnt_qposadr[m.joint(n).id] for n in robot.joint_names])
        self._renderer = None
        self._thread: int | None = None
        self.frames = 0

    def render(
        self,
        camera: tuple[np.ndarray, np.ndarray],
        plates: dict[str, tuple[np.ndarray, np.ndarray]],
        q: np.ndarray | None = None,
        obstacles: dict[str, np.ndarray] | None = None,
    ) -> np.ndarray:
        """One RGB frame (H×W×3 uint8) seen from ``camera`` (rotation world ← optical, position
        [m]) with each plate at its pose, the robot at joint positions ``q`` [rad] and each
        obstacle's centre at its position [m]; a plate without a pose is hidden."""
        mj, d = self._mj, self.data
        if self._renderer is None:
            try:
                self._renderer = mj.Renderer(self.model, self.intrinsics.height, self.intrinsics.width)
            except Exception as exc:  # no OpenGL context: say which backend was tried and what works
                raise SoftprioError(
                    f"rendered camera: MuJoCo could not make an OpenGL context with MUJOCO_GL="
                    f"{os.environ.get('MUJOCO_GL', '')!r} ({type(exc).__name__}: {exc}); set MUJOCO_GL=egl "
                    "(offscreen on the CPU through Mesa, no display needed) or osmesa before softprio is imported"
                ) from exc
            self._thread = threading.get_ident()
        elif self._thread != threading.get_ident():
            raise SoftprioError("rendered camera: render from the thread that rendered first")
        rot, pos = camera
        d.mocap_pos[self._camera_mocap] = pos
        d.mocap_quat[self._camera_mocap] = _quat(rot @ _OPTICAL_TO_MUJOCO)
        for name, mid in self._plate_mocap.items():
            pose = plates.get(name)
            if pose is None:
                d.mocap_pos[mid] = (0.0, 0.0, -1e3)  # far below the floor, out of every view
            else:
                d.mocap_pos[mid], d.mocap_quat[mid] = pose[1], _quat(pose[0])
        for name, mid in self._obstacle_mocap.items():
            d.mocap_pos[mid] = (obstacles or {}).get(name, (0.0, 0.0, -1e3))
        if self._robot is not None and q is not None:
            d.qpos[self._qadr] = self._robot.joint_positions(q)
        mj.mj_forward(self.model, d)
        self._renderer.update_scene(d, camera="softprio/camera")
        self.frames += 1
        return self._renderer.render()

    def close(self) -> None:
        """Free the OpenGL context (from the thread that rendered)."""
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
