"""A pinhole camera: intrinsics [px] and where it is mounted (its optical frame in the world).

Frames: the camera's *optical* frame follows OpenCV's convention (z forward along the view,
x to the image's right, y down). A mount places that frame relative to the world or to a
robot frame (a camera on the flange moves with the arm); positions in m, rotations as 3×3
matrices.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class CameraIntrinsics:
    """Pixel size of the image and the pinhole model: focal lengths fx, fy [px], principal point
    (cx, cy) [px], OpenCV distortion coefficients (k1, k2, p1, p2[, k3 …]; zeros = none)."""

    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float
    distortion: tuple[float, ...] = (0.0, 0.0, 0.0, 0.0, 0.0)

    def __post_init__(self) -> None:
        if self.width <= 0 or self.height <= 0:
            raise ValueError(f"camera image size must be positive, got {self.width}×{self.height} px")
        if not (self.fx > 0 and self.fy > 0):
            raise ValueError(f"camera focal lengths must be > 0 px, got fx={self.fx}, fy={self.fy}")
        values = (self.fx, self.fy, self.cx, self.cy, *self.distortion)
        if not all(math.isfinite(x) for x in values):
            raise ValueError("camera intrinsics must be finite numbers")

    @classmethod
    def from_fovy(cls, width: int, height: int, fovy_deg: float) -> CameraIntrinsics:
        """Square pixels and a centred principal point for a vertical field of view [deg]
        (MuJoCo's camera model). The centre is ((width − 1)/2, (height − 1)/2) in OpenCV's
        pixel coordinates, whose integers are pixel centres."""
        if not 0 < fovy_deg < 180:
            raise ValueError(f"vertical field of view must be in (0, 180) deg, got {fovy_deg}")
        f = 0.5 * height / math.tan(math.radians(fovy_deg) / 2)
        return cls(int(width), int(height), f, f, (width - 1) / 2, (height - 1) / 2)

    @property
    def fovy_deg(self) -> float:
        """Vertical field of view [deg] (of the pinhole, distortion ignored)."""
        return math.degrees(2 * math.atan(0.5 * self.height / self.fy))

    @property
    def matrix(self) -> np.ndarray:
        """The 3×3 camera matrix K."""
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])

    @property
    def distortion_array(self) -> np.ndarray:
        return np.asarray(self.distortion, dtype=float)

    def project(self, points_cam: np.ndarray) -> np.ndarray:
        """Pixels (N, 2) of points (N, 3) [m] in the optical frame (no distortion; z > 0)."""
        p = np.atleast_2d(points_cam)
        return np.column_stack((self.fx * p[:, 0] / p[:, 2] + self.cx, self.fy * p[:, 1] / p[:, 2] + self.cy))


def look_at(eye: np.ndarray, target: np.ndarray, up: np.ndarray | None = None) -> np.ndarray:
    """Rotation (world ← optical frame) of a camera at ``eye`` looking at ``target`` [m], the
    image's up as close to ``up`` (default the world's +z) as the view allows."""
    up = np.array([0.0, 0.0, 1.0]) if up is None else np.asarray(up, float)
    z = np.asarray(target, float) - np.asarray(eye, float)
    norm = np.linalg.norm(z)
    if norm < 1e-9:
        raise ValueError("look_at: the camera and the point it looks at coincide")
    z = z / norm
    x = np.cross(z, up)  # image x = forward × up; image y (down) = z × x
    if np.linalg.norm(x) < 1e-9:
        raise ValueError("look_at: the view direction is parallel to 'up'; give another up vector")
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    return np.column_stack((x, y, z))


@dataclass(frozen=True)
class CameraMount:
    """The optical frame's pose: ``rotation`` (parent ← optical) and ``position`` [m] in the
    ``parent`` frame, which is ``"world"`` or a frame of the robot (e.g. its flange)."""

    position: np.ndarray
    rotation: np.ndarray
    parent: str = "world"

    def __post_init__(self) -> None:
        p = np.asarray(self.position, dtype=float).reshape(3)
        r = np.asarray(self.rotation, dtype=float).reshape(3, 3)
        if not np.all(np.isfinite(p)) or not np.all(np.isfinite(r)):
            raise ValueError("camera mount: position and rotation must be finite")
        if not np.allclose(r.T @ r, np.eye(3), atol=1e-6) or np.linalg.det(r) < 0:
            raise ValueError("camera mount: rotation is not a rotation matrix (orthonormal, det +1)")
        object.__setattr__(self, "position", p)
        object.__setattr__(self, "rotation", r)

    def in_world(self, parent_pose: tuple[np.ndarray, np.ndarray] | None = None) -> tuple[np.ndarray, np.ndarray]:
        """(rotation world ← optical, position [m]) given the parent's pose (R, p) in the world
        (None for a world mount)."""
        if parent_pose is None:
            if self.parent != "world":
                raise ValueError(f"camera mounted on {self.parent!r}: its pose in the world is needed")
            return self.rotation, self.position
        r_p, p_p = parent_pose
        return r_p @ self.rotation, p_p + r_p @ self.position
