"""Square fiducial markers (ArUco): their images, their detection in a frame and their pose.

ArUco rather than AprilTag: OpenCV ships the detector, the dictionaries and the ChArUco
calibration board in one maintained package, so detection, pose and calibration share one
dependency; a 4×4 dictionary keeps the cells large, which is what matters at 1-2 m on a
640×480 image.

Marker frame (OpenCV's): origin at the marker's centre, x to the right and y up as the marker
is printed, z out of the printed face. ``size`` is the black square's side [m], without the
white quiet zone around it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from softprio.errors import SoftprioError
from softprio.perception.camera import CameraIntrinsics

#: The dictionaries a scenario may name, by OpenCV's constant.
DICTIONARIES = ("4X4_50", "4X4_100", "4X4_250", "5X5_50", "5X5_100", "6X6_50", "6X6_250", "APRILTAG_36h11")


def cv2_module():
    """OpenCV, or an error saying which extra installs it."""
    try:
        import cv2
    except ImportError as exc:  # pragma: no cover - depends on the installation
        raise SoftprioError("the camera needs OpenCV: pip install 'softprio[camera]'") from exc
    return cv2


def dictionary(name: str):
    """OpenCV's predefined marker dictionary ``name`` (e.g. ``"4X4_50"``)."""
    if name not in DICTIONARIES:
        raise SoftprioError(f"unknown marker dictionary {name!r}; known: {', '.join(DICTIONARIES)}")
    cv2 = cv2_module()
    return cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, f"DICT_{name}"))


def marker_image(marker_id: int, pixels: int = 120, border: int = 24, dictionary_name: str = "4X4_50") -> np.ndarray:
    """The printable marker ``marker_id`` as a grey image (uint8): the black square of
    ``pixels`` px inside a white quiet zone of ``border`` px on every side."""
    cv2 = cv2_module()
    d = dictionary(dictionary_name)
    if not 0 <= marker_id < d.bytesList.shape[0]:
        raise SoftprioError(f"marker id {marker_id} is not in dictionary {dictionary_name} "
                            f"(ids 0-{d.bytesList.shape[0] - 1})")  # fmt: skip
    img = cv2.aruco.generateImageMarker(d, int(marker_id), int(pixels))
    return cv2.copyMakeBorder(img, border, border, border, border, cv2.BORDER_CONSTANT, value=255)


@dataclass(frozen=True)
class Detection:
    """One marker found in a frame: its id and its four corners [px] (OpenCV's order: top
    left, top right, bottom right, bottom left of the printed marker)."""

    marker_id: int
    corners: np.ndarray


class MarkerDetector:
    """Finds the markers of one dictionary in grey or RGB images (OpenCV's ArucoDetector with
    sub-pixel corner refinement, which the pose's accuracy at 1 m and more needs)."""

    def __init__(self, dictionary_name: str = "4X4_50") -> None:
        cv2 = self._cv2 = cv2_module()
        params = cv2.aruco.DetectorParameters()
        params.cornerRefinementMethod = cv2.aruco.CORNER_REFINE_SUBPIX
        self.dictionary_name = dictionary_name
        self._detector = cv2.aruco.ArucoDetector(dictionary(dictionary_name), params)

    def detect(self, image: np.ndarray) -> list[Detection]:
        """The markers in ``image`` (H×W grey or H×W×3 RGB, uint8)."""
        if image.ndim == 3:
            image = self._cv2.cvtColor(image, self._cv2.COLOR_RGB2GRAY)
        corners, ids, _ = self._detector.detectMarkers(image)
        if ids is None:
            return []
        return [Detection(int(i), c.reshape(4, 2).astype(float)) for i, c in zip(ids.ravel(), corners, strict=True)]


def marker_corners(size: float) -> np.ndarray:
    """The four corners (4, 3) [m] of a marker of ``size`` in its own frame, in OpenCV's order."""
    h = size / 2
    return np.array([[-h, h, 0.0], [h, h, 0.0], [h, -h, 0.0], [-h, -h, 0.0]])


def reprojection_error(corners: np.ndarray, size: float, intrinsics: CameraIntrinsics,
                       pose: tuple[np.ndarray, np.ndarray]) -> float:  # fmt: skip
    """Largest distance [px] between the detected corners and the corners of a square marker at
    ``pose`` (rotation optical ← marker, centre [m]) projected back: a marker partly hidden, or
    a corner caught on an edge in front of it, detects as a quadrilateral no square projects to."""
    cv2 = cv2_module()
    rvec, _ = cv2.Rodrigues(pose[0])
    px, _ = cv2.projectPoints(marker_corners(size), rvec, pose[1], intrinsics.matrix, intrinsics.distortion_array)
    return float(np.linalg.norm(px.reshape(4, 2) - np.asarray(corners, float).reshape(4, 2), axis=1).max())


def marker_pose(corners: np.ndarray, size: float, intrinsics: CameraIntrinsics) -> tuple[np.ndarray, np.ndarray]:
    """The marker's pose in the camera's optical frame from its four corners [px]: (rotation
    optical ← marker, position [m] of its centre). OpenCV's IPPE for squares: the planar
    solution exact for four coplanar points, not an iterative fit that can fall into the
    mirrored pose."""
    cv2 = cv2_module()
    obj = marker_corners(size)
    ok, rvec, tvec = cv2.solvePnP(obj, np.asarray(corners, float).reshape(4, 1, 2), intrinsics.matrix,
                                  intrinsics.distortion_array, flags=cv2.SOLVEPNP_IPPE_SQUARE)  # fmt: skip
    if not ok:
        raise SoftprioError("marker pose: solvePnP found no pose for the corners")
    rot, _ = cv2.Rodrigues(rvec)
    return rot, tvec.reshape(3)
