"""From detected markers to the world positions of the obstacles and targets they are fixed to.

A binding ties one marker id to one obstacle or target: the marker's black square is ``size``
[m] on a side, and the bound point (an obstacle's centre, a target) sits at ``offset`` [m] in
the marker's frame (x right and y up as printed, z out of the face: a ball's centre behind a
marker stuck on it has a negative z).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from softprio.errors import SoftprioError
from softprio.perception.camera import CameraIntrinsics
from softprio.perception.markers import Detection, marker_pose, reprojection_error


def upright_rotation(facing: np.ndarray) -> np.ndarray:
    """Rotation (world ← marker) of a marker whose face points along ``facing``, printed
    upright: its y as close to the world's +z as the facing allows."""
    z = np.asarray(facing, float) / np.linalg.norm(facing)
    up = np.array([0.0, 0.0, 1.0]) if abs(z[2]) < 0.95 else np.array([0.0, 1.0, 0.0])
    x = np.cross(up, z)
    x /= np.linalg.norm(x)
    return np.column_stack((x, np.cross(z, x), z))


@dataclass(frozen=True)
class MarkerBinding:
    """Marker ``marker_id`` of ``size`` [m] fixed to obstacle or target ``name`` (``kind``),
    whose point is ``offset`` [m] in the marker frame; ``max_speed`` [m/s] bounds how fast the
    bound body can move (what an unseen obstacle's clearance grows with). ``rotation`` (world ←
    marker), when the marker's mounting is known (a body that only translates), places the
    offset instead of the measured rotation: a small or distant square's rotation is the least
    certain part of its pose (its two planar solutions nearly tie), its centre the most."""

    marker_id: int
    name: str
    kind: str
    size: float
    offset: np.ndarray = field(default_factory=lambda: np.zeros(3))
    max_speed: float = 0.25
    rotation: np.ndarray | None = None

    def place(self, rotation: np.ndarray, position: np.ndarray) -> np.ndarray:
        """The bound point [m] of a marker seen at (rotation, centre) in some frame (the known
        rotation, when given, is the world's: pass a world pose then)."""
        return position + (rotation if self.rotation is None else self.rotation) @ self.offset

    def __post_init__(self) -> None:
        if self.kind not in ("obstacle", "target"):
            raise SoftprioError(f"marker {self.marker_id}: kind must be 'obstacle' or 'target', got {self.kind!r}")
        if not self.size > 0:
            raise SoftprioError(f"marker {self.marker_id}: size must be > 0 m, got {self.size}")
        offset = np.asarray(self.offset, dtype=float).reshape(3)
        if not np.all(np.isfinite(offset)):
            raise SoftprioError(f"marker {self.marker_id}: offset must be finite")
        object.__setattr__(self, "offset", offset)
        if self.rotation is not None:
            r = np.asarray(self.rotation, dtype=float).reshape(3, 3)
            if not np.allclose(r.T @ r, np.eye(3), atol=1e-6) or np.linalg.det(r) < 0:
                raise SoftprioError(f"marker {self.marker_id}: rotation is not a rotation matrix")
            object.__setattr__(self, "rotation", r)


@dataclass
class MarkerSighting:
    """One bound marker seen in one frame: the bound point's world position [m] and the
    marker's pose in the world (rotation world ← marker, centre [m])."""

    name: str
    position: np.ndarray
    marker_rotation: np.ndarray
    marker_position: np.ndarray
    reprojection_px: float = 0.0


class MarkerTracker:
    """Turns a frame's detections into sightings of the bound obstacles and targets.

    Markers of ids nobody bound are ignored (counted in :attr:`unbound`); two bindings of one
    id, or of one name, are refused.
    """

    def __init__(self, bindings: list[MarkerBinding], intrinsics: CameraIntrinsics) -> None:
        ids = [b.marker_id for b in bindings]
        names = [b.name for b in bindings]
        for values, what in ((ids, "marker id"), (names, "bound name")):
            twice = sorted({x for x in values if values.count(x) > 1})
            if twice:
                raise SoftprioError(f"camera markers: {what} bound twice: {twice}")
        self.bindings = {b.marker_id: b for b in bindings}
        self.intrinsics = intrinsics
        self.unbound = 0

    def sightings(self, detections: list[Detection], camera: tuple[np.ndarray, np.ndarray]) -> list[MarkerSighting]:
        """The bound points seen in one frame taken from ``camera`` (rotation world ← optical,
        position [m]). A marker detected twice in one frame (a reflection, a second print) is
        dropped: which one is real cannot be told."""
        r_wc, p_wc = camera
        counts: dict[int, int] = {}
        for d in detections:
            counts[d.marker_id] = counts.get(d.marker_id, 0) + 1
        out = []
        for d in detections:
            b = self.bindings.get(d.marker_id)
            if b is None:
                self.unbound += 1
                continue
            if counts[d.marker_id] > 1:
                continue
            r_cm, p_cm = marker_pose(d.corners, b.size, self.intrinsics)
            r_wm, p_wm = r_wc @ r_cm, p_wc + r_wc @ p_cm
            error = reprojection_error(d.corners, b.size, self.intrinsics, (r_cm, p_cm))
            out.append(MarkerSighting(b.name, b.place(r_wm, p_wm), r_wm, p_wm, error))
        return out
