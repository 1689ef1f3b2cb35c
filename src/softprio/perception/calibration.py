"""Camera calibration with a ChArUco board: the intrinsics, a fixed camera's pose in the world
and a flange camera's hand-eye transform, and the scenario block that records them.

ChArUco rather than a plain chessboard: every corner is named by the markers around it, so a
view that shows only part of the board (close up, or tilted out of the image) still gives
matched points, and the board's orientation is never ambiguous.

Frames (positions in m, rotations as 3×3 matrices, ``R_a_b`` maps b-frame vectors to a):

- *board* frame (OpenCV's ChArUco frame): origin at the board's outer corner that is the top
  left of the printed image, x along the ``squares_x`` direction (the image's right), y along
  ``squares_y`` (the image's *down*), hence z = x × y *into* the printed face.
- *plate* frame (:class:`~softprio.perception.render.Plate`): origin at the printed image's
  centre, x to its right, y to its top, z *out of* the printed face.
- *optical* frame of the camera (OpenCV's): z forward, x to the image's right, y down.

:func:`board_to_plate` gives the board frame in the plate frame (found by rendering a plate and
locating its corners, see ``tests/test_camera_calibration.py``): a half turn about x, and the
origin shifted from the centre to the top-left corner of the squares.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from softprio.errors import SoftprioError
from softprio.perception.camera import CameraIntrinsics, CameraMount
from softprio.perception.markers import DICTIONARIES, cv2_module, dictionary
from softprio.perception.render import Plate

#: A view with fewer ChArUco corners than this is skipped: a handful of corners pins the pose
#: only weakly and the homography that seeds calibrateCamera needs at least 4 of them.
MIN_CORNERS = 8
#: calibrateCamera fits 9 numbers (fx, fy, cx, cy, 5 distortion coefficients) plus 6 per view;
#: with fewer than 4 views of a plane the fit is under-constrained or barely determined.
MIN_INTRINSICS_VIEWS = 4
#: calibrateHandEye needs two motions (three poses) about non-parallel axes.
MIN_HAND_EYE_VIEWS = 3

_HAND_EYE_METHODS = ("park", "tsai", "horaud", "andreff", "daniilidis")

Pose = tuple[np.ndarray, np.ndarray]


def _dictionary_size(name: str) -> int:
    return int(dictionary(name).bytesList.shape[0])


@dataclass(frozen=True)
class CharucoBoardSpec:
    """A ChArUco board: ``squares_x`` × ``squares_y`` chessboard squares of ``square_size`` [m],
    a marker of ``marker_size`` [m] in every white square, markers from ``dictionary_name``.

    The default dictionary has 100 markers of 5×5 bits: enough for boards up to 200 squares
    (e.g. 14×14), where 4X4_50 stops at 100 squares.
    """

    squares_x: int
    squares_y: int
    square_size: float
    marker_size: float
    dictionary_name: str = "5X5_100"

    def __post_init__(self) -> None:
        if self.squares_x < 2 or self.squares_y < 2:
            raise SoftprioError(f"ChArUco board: needs at least 2×2 squares, got {self.squares_x}×{self.squares_y}")
        if not (self.square_size > 0 and 0 < self.marker_size < self.square_size):
            raise SoftprioError(f"ChArUco board: need 0 < marker_size < square_size, got marker_size="
                                f"{self.marker_size} m, square_size={self.square_size} m")  # fmt: skip
        if self.dictionary_name not in DICTIONARIES:
            raise SoftprioError(f"ChArUco board: unknown marker dictionary {self.dictionary_name!r}; "
                                f"known: {', '.join(DICTIONARIES)}")  # fmt: skip
        # OpenCV builds such a board without complaint and then reuses no id: its extra
        # markers are simply never detected, so the board silently loses its far squares.
        needed, available = self.marker_count, _dictionary_size(self.dictionary_name)
        if needed > available:
            raise SoftprioError(f"ChArUco board: {self.squares_x}×{self.squares_y} squares need {needed} markers but "
                                f"dictionary {self.dictionary_name} has {available}; take a larger dictionary "
                                "(e.g. 5X5_100, 6X6_250) or fewer squares")  # fmt: skip

    @property
    def marker_count(self) -> int:
        """Markers on the board: one in every white square (the top-left square is black)."""
        return self.squares_x * self.squares_y // 2

    @property
    def size(self) -> tuple[float, float]:
        """The squares' extent (x, y) [m], without the white margin."""
        return self.squares_x * self.square_size, self.squares_y * self.square_size

    def board(self):
        """OpenCV's ``cv2.aruco.CharucoBoard`` of this spec (object points in m, board frame)."""
        cv2 = cv2_module()
        return cv2.aruco.CharucoBoard((self.squares_x, self.squares_y), float(self.square_size),
                                      float(self.marker_size), dictionary(self.dictionary_name))  # fmt: skip

    def margin_pixels(self, pixels_per_square: int, margin_squares: float = 0.5) -> int:
        """The white margin [px] of :meth:`image` around the squares."""
        return round(margin_squares * pixels_per_square)

    def image(self, pixels_per_square: int = 80, margin_squares: float = 0.5) -> np.ndarray:
        """The printable board (grey uint8): squares of ``pixels_per_square`` px, framed by a white
        margin of ``margin_squares`` squares, which the black edge squares need to be told from
        whatever the board lies on."""
        if pixels_per_square < 10:
            raise SoftprioError(f"ChArUco board image: {pixels_per_square} px per square is too few to draw markers")
        if margin_squares < 0:
            raise SoftprioError(f"ChArUco board image: the margin must be >= 0 squares, got {margin_squares}")
        cv2 = cv2_module()
        w, h = self.squares_x * pixels_per_square, self.squares_y * pixels_per_square
        # No margin from generateImage: it fits the board into what is left and would make the
        # squares a non-integer number of pixels; a border added after keeps them exact.
        img = self.board().generateImage((w, h), marginSize=0, borderBits=1)
        m = self.margin_pixels(pixels_per_square, margin_squares)
        return cv2.copyMakeBorder(img, m, m, m, m, cv2.BORDER_CONSTANT, value=255)

    def plate(self, name: str = "charuco", pixels_per_square: int = 80, margin_squares: float = 0.5,
              thickness: float = 0.005) -> Plate:  # fmt: skip
        """A :class:`Plate` printing :meth:`image` so that each square is ``square_size`` [m]: its
        width includes the margin on both sides."""
        img = self.image(pixels_per_square, margin_squares)
        width = img.shape[1] / pixels_per_square * self.square_size
        return Plate(name=name, image=img, width=width, thickness=thickness)

    def plate_pose(self, board_pose_world: Pose) -> Pose:
        """The plate's pose (rotation world ← plate, position [m]) that puts the board frame at
        ``board_pose_world`` (rotation world ← board, position [m]): what a renderer needs."""
        r_wb, p_wb = board_pose_world
        r_pb, p_pb = board_to_plate(self)
        r_wp = np.asarray(r_wb, float) @ r_pb.T
        return r_wp, np.asarray(p_wb, float) - r_wp @ p_pb


def board_to_plate(spec: CharucoBoardSpec) -> Pose:
    """The board frame in the plate frame: (rotation plate ← board, position [m] of the board's
    origin), so that ``x_plate = R @ x_board + p``.

    The board's origin is the squares' top-left corner as printed, half the squares' extent left
    of and above the plate's centre (the margin is symmetric, so it does not enter); the board's
    y runs down the print and its z into it, the plate's y up and z out: a half turn about x.
    """
    sx, sy = spec.size
    return np.diag([1.0, -1.0, -1.0]), np.array([-sx / 2, sy / 2, 0.0])


def _grey(image: np.ndarray) -> np.ndarray:
    img = np.asarray(image)
    if img.dtype != np.uint8 or img.ndim not in (2, 3):
        raise SoftprioError("calibration: images must be uint8, H×W grey or H×W×3 RGB")
    if img.ndim == 3:
        return cv2_module().cvtColor(img, cv2_module().COLOR_RGB2GRAY)
    return img


def _check_size(image: np.ndarray, intrinsics: CameraIntrinsics, what: str) -> None:
    h, w = np.asarray(image).shape[:2]
    if (w, h) != (intrinsics.width, intrinsics.height):
        raise SoftprioError(f"{what}: the image is {w}×{h} px but the intrinsics are for "
                            f"{intrinsics.width}×{intrinsics.height} px")  # fmt: skip


class _BoardFinder:
    """ChArUco corners of one board in images: matched (object points [m] in the board frame,
    image points [px]), or None for a view that shows too few of them."""

    def __init__(self, spec: CharucoBoardSpec, min_corners: int = MIN_CORNERS) -> None:
        cv2 = self._cv2 = cv2_module()
        self.board = spec.board()
        self.min_corners = max(int(min_corners), 4)
        params = cv2.aruco.DetectorParameters()
        # Reading each bit from 10×10 resampled pixels instead of 4×4 keeps markers of 2-3 px per
        # bit (a 5×5 marker at 1 m and more) from failing on one blurred bit.
        params.perspectiveRemovePixelPerCell = 10
        charuco = cv2.aruco.CharucoParameters()
        # The board's layout predicts where a missed marker is; looking there again recovers it
        # and the two to four corners it names.
        charuco.tryRefineMarkers = True
        self._detector = cv2.aruco.CharucoDetector(self.board, charuco, params)
        self.corner_counts: list[int] = []

    def find(self, image: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
        corners, ids, _, _ = self._detector.detectBoard(_grey(image))
        n = 0 if ids is None else len(ids)
        self.corner_counts.append(n)
        if n < self.min_corners:
            return None
        # Corners along one line of the board leave the pose (and a homography) undetermined.
        if self.board.checkCharucoCornersCollinear(ids):
            return None
        obj, img = self.board.matchImagePoints(corners, ids)
        return obj.reshape(-1, 3).astype(np.float64), img.reshape(-1, 2).astype(np.float64)


def _board_in_camera(obj: np.ndarray, img: np.ndarray, intrinsics: CameraIntrinsics) -> tuple[Pose, float]:
    """(rotation optical ← board, position [m]) of the board from matched corners, and the rms
    reprojection error [px]. IPPE first (the exact planar solution, no mirrored local minimum),
    then Levenberg-Marquardt on all corners for the least-squares pose."""
    cv2 = cv2_module()
    k, dist = intrinsics.matrix, intrinsics.distortion_array
    ok, rvec, tvec = cv2.solvePnP(obj, img, k, dist, flags=cv2.SOLVEPNP_IPPE)
    if not ok:
        raise SoftprioError("calibration: solvePnP found no board pose for the detected corners")
    rvec, tvec = cv2.solvePnPRefineLM(obj, img, k, dist, rvec, tvec)
    proj, _ = cv2.projectPoints(obj, rvec, tvec, k, dist)
    rms = float(np.sqrt(np.mean(np.sum((proj.reshape(-1, 2) - img) ** 2, axis=1))))
    rot, _ = cv2.Rodrigues(rvec)
    return (rot, tvec.reshape(3)), rms


def calibrate_intrinsics(
    images: list[np.ndarray], board_spec: CharucoBoardSpec, min_corners: int = MIN_CORNERS, fix_k3: bool = False
) -> tuple[CameraIntrinsics, float, list[int]]:
    """The camera's intrinsics from views of the board (all of one size, grey or RGB uint8).

    Returns the intrinsics (fx, fy, cx, cy [px], distortion k1, k2, p1, p2, k3), the rms
    reprojection error [px] of the fit and the indices of the views it used (the others showed
    fewer than ``min_corners`` corners, or only collinear ones). Raises
    :class:`~softprio.errors.SoftprioError` with fewer than 4 usable views.

    Views should vary: distances, tilts of 20-40° about both axes and the board in the image's
    corners as well as its centre; tilts fix the focal length, off-centre views the distortion.
    ``fix_k3`` keeps k3 at 0: for an ordinary (not wide-angle) lens, or when the views leave the
    image's corners empty, where a free k3 is extrapolated and can bend them by tens of pixels.
    """
    if not images:
        raise SoftprioError("intrinsics calibration: no images given")
    cv2 = cv2_module()
    shape = _grey(images[0]).shape
    finder = _BoardFinder(board_spec, min_corners)
    obj_points, img_points, used = [], [], []
    for i, image in enumerate(images):
        if _grey(image).shape != shape:
            raise SoftprioError(f"intrinsics calibration: image {i} is {image.shape[1]}×{image.shape[0]} px, the "
                                f"first {shape[1]}×{shape[0]} px; calibrate one camera mode at a time")  # fmt: skip
        found = finder.find(image)
        if found is not None:
            obj_points.append(found[0].astype(np.float32))
            img_points.append(found[1].astype(np.float32))
            used.append(i)
    if len(used) < MIN_INTRINSICS_VIEWS:
        raise SoftprioError(f"intrinsics calibration: {len(used)} of {len(images)} views show the board with at least "
                            f"{finder.min_corners} non-collinear corners (corners per view: {finder.corner_counts}); "
                            f"need {MIN_INTRINSICS_VIEWS} or more: bring the board closer or light it")  # fmt: skip
    h, w = shape
    criteria = (cv2.TERM_CRITERIA_COUNT + cv2.TERM_CRITERIA_EPS, 200, 1e-10)
    flags = cv2.CALIB_FIX_K3 if fix_k3 else 0
    rms, k, dist, _, _ = cv2.calibrateCamera(obj_points, img_points, (w, h), None, None, flags=flags, criteria=criteria)
    d = tuple(float(x) for x in np.asarray(dist).ravel()[:5])
    intrinsics = CameraIntrinsics(w, h, float(k[0, 0]), float(k[1, 1]), float(k[0, 2]), float(k[1, 2]), d)
    return intrinsics, float(rms), used


def camera_to_world(
    image: np.ndarray, intrinsics: CameraIntrinsics, board_spec: CharucoBoardSpec, board_pose_world: Pose
) -> tuple[np.ndarray, np.ndarray, float]:
    """A fixed camera's optical frame in the world from one image of the board lying at a known
    pose ``board_pose_world`` (rotation world ← board, position [m] of the board frame's
    origin, see the module docstring for that frame).

    Returns (rotation world ← optical, position [m], rms reprojection error [px]).
    """
    _check_size(image, intrinsics, "camera pose")
    found = _BoardFinder(board_spec).find(image)
    if found is None:
        raise SoftprioError(f"camera pose: the image shows fewer than {MIN_CORNERS} non-collinear board corners")
    (r_ob, p_ob), rms = _board_in_camera(*found, intrinsics)
    r_wb, p_wb = (np.asarray(x, float) for x in board_pose_world)
    r_wo = r_wb @ r_ob.T
    return r_wo, p_wb - r_wo @ p_ob, rms


def _rotation_angle(r: np.ndarray) -> float:
    return float(np.arccos(np.clip((np.trace(r) - 1) / 2, -1.0, 1.0)))


def hand_eye(
    flange_poses: list[Pose],
    images: list[np.ndarray],
    intrinsics: CameraIntrinsics,
    board_spec: CharucoBoardSpec,
    method: str = "park",
) -> Pose:
    """The camera on the flange: (rotation flange ← optical, position [m] of the optical centre
    in the flange frame), from views of a board fixed anywhere in the world.

    ``flange_poses[i]`` is the flange's pose (rotation world ← flange, position [m]) from the
    robot's kinematics when ``images[i]`` was taken. Views without enough corners are skipped;
    at least 3 usable views with rotations about two different axes are needed (more, with
    large rotations, is much better: the rotation's error goes as 1/angle).

    The method is Park & Martin's by default: the rotation by least squares on the rotation group
    over all motions, then the translation by linear least squares. All methods agree (< 0.5 mm)
    on exact flange poses; with the flange poses off by 1 mm and 1 mrad, as a robot's kinematics
    are, Park's was the least thrown (10 rendered views: 0.9 mm, against 1.2 mm for Tsai's,
    1.6 mm for Daniilidis's, whose joint dual-quaternion fit lets rotation noise into the
    translation, and 3.2 mm for Andreff's).
    """
    if len(flange_poses) != len(images):
        raise SoftprioError(f"hand-eye calibration: {len(flange_poses)} flange poses but {len(images)} images")
    if method not in _HAND_EYE_METHODS:
        raise SoftprioError(f"hand-eye calibration: unknown method {method!r}; known: {', '.join(_HAND_EYE_METHODS)}")
    if len(images) < MIN_HAND_EYE_VIEWS:
        raise SoftprioError(f"hand-eye calibration: {len(images)} views; need {MIN_HAND_EYE_VIEWS} or more flange "
                            "poses with the board in view")  # fmt: skip
    cv2 = cv2_module()
    finder = _BoardFinder(board_spec)
    r_wf, p_wf, r_ob, p_ob = [], [], [], []
    for (r, p), image in zip(flange_poses, images, strict=True):
        _check_size(image, intrinsics, "hand-eye calibration")
        found = finder.find(image)
        if found is None:
            continue
        (rb, pb), _ = _board_in_camera(*found, intrinsics)
        r_wf.append(np.asarray(r, float))
        p_wf.append(np.asarray(p, float).reshape(3))
        r_ob.append(rb)
        p_ob.append(pb)
    if len(r_wf) < MIN_HAND_EYE_VIEWS:
        raise SoftprioError(f"hand-eye calibration: {len(r_wf)} of {len(images)} views show the board with at least "
                            f"{finder.min_corners} corners (corners per view: {finder.corner_counts}); "
                            f"need {MIN_HAND_EYE_VIEWS} or more")  # fmt: skip
    # Rotations all about one axis leave the offset along that axis undetermined.
    axes = []
    for a in range(len(r_wf)):
        for b in range(a + 1, len(r_wf)):
            rel = r_wf[a].T @ r_wf[b]
            if _rotation_angle(rel) > np.radians(2.0):
                rvec, _ = cv2.Rodrigues(rel)
                axes.append(rvec.ravel() / np.linalg.norm(rvec))
    if len(axes) < 2 or np.linalg.svd(np.array(axes), compute_uv=False)[1] < np.sin(np.radians(5.0)):
        raise SoftprioError("hand-eye calibration: the flange must rotate between views about at least two "
                            "different axes (by more than a few degrees)")  # fmt: skip
    flag = getattr(cv2, f"CALIB_HAND_EYE_{method.upper()}")
    # OpenCV's names: gripper2base = world ← flange, target2cam = optical ← board,
    # cam2gripper = flange ← optical.
    r_fo, p_fo = cv2.calibrateHandEye(r_wf, p_wf, r_ob, p_ob, method=flag)
    return np.asarray(r_fo, float), np.asarray(p_fo, float).reshape(3)


def camera_block(intrinsics: CameraIntrinsics, mount: CameraMount) -> dict[str, Any]:
    """The scenario's camera block as plain YAML-able values: ``intrinsics`` {width, height [px],
    fx, fy, cx, cy [px], distortion} and ``mount`` {parent, position [m], rotation (3×3, parent ←
    optical)}."""
    k = intrinsics
    return {
        "intrinsics": {
            "width": int(k.width),
            "height": int(k.height),
            "fx": float(k.fx),
            "fy": float(k.fy),
            "cx": float(k.cx),
            "cy": float(k.cy),
            "distortion": [float(x) for x in k.distortion],
        },
        "mount": {
            "parent": str(mount.parent),
            "position": [float(x) for x in mount.position],
            "rotation": [[float(x) for x in row] for row in mount.rotation],
        },
    }


def write_camera_block(
    target: str | os.PathLike[str] | dict[str, Any] | None, intrinsics: CameraIntrinsics, mount: CameraMount
) -> dict[str, Any]:
    """Record a calibration in a scenario's camera block and return that block.

    ``target`` is a camera block (a dict, updated in place: its ``intrinsics`` and ``mount``
    replaced, other keys kept), None (a new block) or the path of a scenario YAML file, whose
    ``sensor.camera.intrinsics`` and ``sensor.camera.mount`` are set and which is written back
    with its other content (the YAML's comments are not kept).
    """
    block = camera_block(intrinsics, mount)
    if target is None:
        return block
    if isinstance(target, dict):
        target.update(block)
        return target
    import yaml

    path = Path(target)
    if not path.is_file():
        raise SoftprioError(f"camera block: no scenario file {path}")
    try:
        doc = yaml.safe_load(path.read_text())
    except yaml.YAMLError as exc:
        raise SoftprioError(f"camera block: {path} is not valid YAML: {exc}") from exc
    doc = {} if doc is None else doc
    if not isinstance(doc, dict):
        raise SoftprioError(f"camera block: {path} does not hold a scenario (a mapping at the top)")
    node = doc
    for key in ("sensor", "camera"):
        child = node.setdefault(key, {})
        if child is None:
            child = node[key] = {}
        if not isinstance(child, dict):
            raise SoftprioError(f"camera block: {path}: {key!r} is not a mapping")
        node = child
    node.update(block)
    path.write_text(yaml.safe_dump(doc, sort_keys=False, default_flow_style=None))
    return node
