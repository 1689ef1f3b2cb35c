"""ChArUco calibration checked against the truth of rendered images: the board frame's place on
its plate, a camera's intrinsics, a fixed camera's pose in the world and a flange camera's
hand-eye transform, each recovered from frames MuJoCo draws with known intrinsics and poses.

One renderer for the module, used from the test's (main) thread only: an OpenGL context stays
with the thread that made it.
"""

from __future__ import annotations

import numpy as np
import pytest

cv2 = pytest.importorskip("cv2")
pytest.importorskip("mujoco")

from softprio.errors import SoftprioError  # noqa: E402
from softprio.perception.calibration import (  # noqa: E402
    CharucoBoardSpec,
    board_to_plate,
    calibrate_intrinsics,
    camera_to_world,
    hand_eye,
    write_camera_block,
)
from softprio.perception.camera import CameraIntrinsics, CameraMount, look_at  # noqa: E402
from softprio.perception.render import CameraRenderer  # noqa: E402
from softprio.scenario.schema import CameraIntrinsicsSpec, CameraMountSpec  # noqa: E402

TRUTH = CameraIntrinsics.from_fovy(640, 480, 58)
#: 0.42 m × 0.30 m of squares: the whole board fits the view at 0.5 m, and its 5×5 markers
#: (2-3 px a bit) are still read at 1.2 m.
SPEC = CharucoBoardSpec(squares_x=7, squares_y=5, square_size=0.06, marker_size=0.045)
UP = np.array([0.0, 0.0, 1.0])


@pytest.fixture(scope="module")
def renderer():
    r = CameraRenderer(TRUTH, [SPEC.plate("board", pixels_per_square=100)])
    yield r
    r.close()


def _rot_z(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _rot_x(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def _rot_y(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def _angle_deg(r_a: np.ndarray, r_b: np.ndarray) -> float:
    return float(np.degrees(np.arccos(np.clip((np.trace(r_a.T @ r_b) - 1) / 2, -1.0, 1.0))))


def _random_rotation(rng: np.random.Generator) -> np.ndarray:
    q = rng.normal(size=4)
    q /= np.linalg.norm(q)
    w, x, y, z = q
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
    ])  # fmt: skip


#: The board standing on a wall-like stand: tilted 70° back from upright and turned 20°.
BOARD_WORLD = (_rot_z(np.radians(20)) @ _rot_x(np.radians(-110)), np.array([0.7, -0.1, 0.4]))


def _board_corners_world(r_wb: np.ndarray, p_wb: np.ndarray) -> np.ndarray:
    return p_wb + SPEC.board().getChessboardCorners() @ r_wb.T


def test_board_frame_on_the_plate(renderer):
    """The board frame that board_to_plate claims matches where OpenCV locates it in a frame."""
    r_wp = _rot_z(np.radians(15)) @ _rot_x(np.radians(20))
    p_wp = np.array([0.2, 0.1, 0.05])
    eye = np.array([0.35, -0.5, 0.65])  # 0.8 m from the plate
    r_wo = look_at(eye, p_wp, UP)
    img = renderer.render((r_wo, eye), {"board": (r_wp, p_wp)})
    corners, ids, _, _ = cv2.aruco.CharucoDetector(SPEC.board()).detectBoard(cv2.cvtColor(img, cv2.COLOR_RGB2GRAY))
    assert ids is not None and len(ids) >= 20
    obj, pix = SPEC.board().matchImagePoints(corners, ids)
    ok, rvec, tvec = cv2.solvePnP(obj, pix, TRUTH.matrix, TRUTH.distortion_array, flags=cv2.SOLVEPNP_IPPE)
    assert ok
    r_ob = cv2.Rodrigues(rvec)[0]
    r_wb_seen, p_wb_seen = r_wo @ r_ob, eye + r_wo @ tvec.ravel()
    r_pb, p_pb = board_to_plate(SPEC)
    r_wb, p_wb = r_wp @ r_pb, p_wp + r_wp @ p_pb
    err_r, err_p = _angle_deg(r_wb_seen, r_wb), np.linalg.norm(p_wb_seen - p_wb)
    print(f"board on the plate: {err_r:.3f} deg, {1e3 * err_p:.2f} mm")
    assert err_r < 1.0 and err_p < 5e-3
    # The board's y runs down the print (z into it): the plate's −y and −z.
    assert np.allclose(r_pb, np.diag([1.0, -1.0, -1.0]))
    # plate_pose inverts the mapping.
    r_back, p_back = SPEC.plate_pose((r_wb, p_wb))
    assert np.allclose(r_back, r_wp) and np.allclose(p_back, p_wp)


def _calibration_views(renderer, n: int = 12) -> tuple[list[np.ndarray], list[tuple[np.ndarray, np.ndarray]]]:
    """Frames of the board at 0.5-1.2 m, tilted up to ~35° about both axes, rolled, and seen
    off the image's centre (the distortion is fitted from the image's edges)."""
    rng = np.random.default_rng(7)
    r_wb, p_wb = BOARD_WORLD
    centre = p_wb + r_wb @ np.array([SPEC.size[0] / 2, SPEC.size[1] / 2, 0.0])
    normal = -r_wb[:, 2]  # out of the printed face (the board's z goes into it)
    images, cameras = [], []
    for i in range(n):
        dist = 0.5 + 0.7 * i / (n - 1)
        tilt_x, tilt_y = np.radians(rng.uniform(-35, 35, 2))
        view = normal + np.tan(tilt_x) * r_wb[:, 0] + np.tan(tilt_y) * r_wb[:, 1]
        eye = centre + dist * view / np.linalg.norm(view)
        r_wo = look_at(eye, centre, UP) @ _rot_z(np.radians(rng.uniform(-30, 30)))
        # Turn the camera so that the board lands in one of the image's corners, as far out as
        # it fits: the distortion is fitted from the image's edges.
        room = 1 - (0.26 * TRUTH.fx / dist + 15) / np.array([TRUTH.cx, TRUTH.cy])
        corner = np.array([i % 2 * 2 - 1, i // 2 % 2 * 2 - 1])
        u, v = 0.9 * np.clip(room, 0.0, None) * np.array([TRUTH.cx, TRUTH.cy]) / TRUTH.fx * corner
        r_wo = r_wo @ _rot_x(np.arctan(v)) @ _rot_y(-np.arctan(u))
        images.append(renderer.render((r_wo, eye), {"board": SPEC.plate_pose(BOARD_WORLD)}))
        cameras.append((r_wo, eye))
    return images, cameras


def test_intrinsics_from_rendered_views(renderer):
    images, cameras = _calibration_views(renderer)
    k, rms, used = calibrate_intrinsics(images, SPEC)
    print(f"fx {k.fx:.2f} fy {k.fy:.2f} (truth {TRUTH.fx:.2f}), cx {k.cx:.2f} cy {k.cy:.2f}, rms {rms:.3f} px, "
          f"{len(used)} views, distortion {np.round(k.distortion, 4)}")  # fmt: skip
    assert len(used) >= 11
    assert rms < 0.2
    assert abs(k.fx / TRUTH.fx - 1) < 0.003 and abs(k.fy / TRUTH.fy - 1) < 0.003
    assert abs(k.cx - TRUTH.cx) < 3.0 and abs(k.cy - TRUTH.cy) < 3.0
    # The lens is distortion-free: the fitted distortion moves no pixel of the image by much. Not
    # to zero: the tangential terms trade off against the principal point (here ~1.5 px off,
    # which a turn of each view by 0.2° absorbs), so a shift of 1-2 px at the corners remains.
    border = np.array([[x, y] for x in np.linspace(0, 639, 9) for y in np.linspace(0, 479, 7)], dtype=np.float64)
    ideal = cv2.undistortPoints(border.reshape(-1, 1, 2), k.matrix, k.distortion_array, P=k.matrix).reshape(-1, 2)
    shift = float(np.max(np.linalg.norm(ideal - border, axis=1)))
    print(f"largest distortion shift {shift:.2f} px")
    assert shift < 2.5
    # A planar target's scale does not enter the intrinsics; the pose with them does: a board
    # 5 % too large or too small would put this camera ~4 cm off.
    _, p_wo, _ = camera_to_world(images[3], k, SPEC, BOARD_WORLD)
    assert np.linalg.norm(p_wo - cameras[3][1]) < 8e-3


def test_camera_to_world(renderer):
    r_wb, p_wb = BOARD_WORLD
    centre = p_wb + r_wb @ np.array([SPEC.size[0] / 2, SPEC.size[1] / 2, 0.0])
    eye = centre + r_wb @ np.array([0.25, -0.1, -0.75])  # 0.8 m out of the printed face, 20° aside
    r_true = look_at(eye, centre + np.array([0.03, -0.05, 0.02]), UP)
    img = renderer.render((r_true, eye), {"board": SPEC.plate_pose(BOARD_WORLD)})
    r_wo, p_wo, rms = camera_to_world(img, TRUTH, SPEC, BOARD_WORLD)
    err_p, err_r = np.linalg.norm(p_wo - eye), _angle_deg(r_wo, r_true)
    print(f"camera_to_world: {1e3 * err_p:.2f} mm, {err_r:.3f} deg, rms {rms:.3f} px, "
          f"{np.linalg.norm(eye - centre):.2f} m from the board")  # fmt: skip
    assert err_p < 5e-3 and err_r < 0.5 and rms < 0.5


def test_hand_eye_recovers_the_flange_camera(renderer):
    rng = np.random.default_rng(3)
    # The true mount: 8 cm out along the flange's z, 4 cm aside, looking ~20° off the flange axis.
    r_fo = _rot_z(np.radians(90)) @ _rot_x(np.radians(20))
    p_fo = np.array([0.04, -0.01, 0.08])
    r_wb, p_wb = BOARD_WORLD
    centre = p_wb + r_wb @ np.array([SPEC.size[0] / 2, SPEC.size[1] / 2, 0.0])
    flange_poses, images = [], []
    for _ in range(10):
        # A random flange pose with the board in view: pick where the camera should look from,
        # then place the flange behind it with the true mount's inverse.
        eye = centre + rng.uniform(0.5, 0.8) * (-r_wb[:, 2] + r_wb[:, :2] @ rng.uniform(-0.5, 0.5, 2))
        r_cam = look_at(eye, centre + rng.uniform(-0.05, 0.05, 3), UP) @ _rot_z(rng.uniform(-np.pi, np.pi))
        r_wf = r_cam @ r_fo.T
        p_wf = eye - r_wf @ p_fo
        camera = (r_wf @ r_fo, p_wf + r_wf @ p_fo)  # flange ∘ mount
        images.append(renderer.render(camera, {"board": SPEC.plate_pose(BOARD_WORLD)}))
        flange_poses.append((r_wf, p_wf))
    r_est, p_est = hand_eye(flange_poses, images, TRUTH, SPEC)
    err_p, err_r = np.linalg.norm(p_est - p_fo), _angle_deg(r_est, r_fo)
    print(f"hand_eye: {1e3 * err_p:.2f} mm, {err_r:.3f} deg")
    assert err_p < 5e-3 and err_r < 1.0
    with pytest.raises(SoftprioError, match="3 or more"):
        hand_eye(flange_poses[:2], images[:2], TRUTH, SPEC)
    # Turns about one axis only leave the offset along it open.
    about_z = [(_rot_z(0.3 * i), p) for i, (_, p) in enumerate(flange_poses)]
    with pytest.raises(SoftprioError, match="two different axes"):
        hand_eye(about_z, images, TRUTH, SPEC)


def test_errors_name_the_problem():
    blank = np.full((480, 640), 255, np.uint8)
    with pytest.raises(SoftprioError, match=r"0 of 5 views.*need 4"):
        calibrate_intrinsics([blank] * 5, SPEC)
    with pytest.raises(SoftprioError, match=r"need 60 markers but dictionary 4X4_50 has 50"):
        CharucoBoardSpec(11, 11, 0.03, 0.022, "4X4_50")
    assert CharucoBoardSpec(11, 11, 0.03, 0.022).marker_count == 60  # the default 5X5_100 holds them
    with pytest.raises(SoftprioError, match="marker_size < square_size"):
        CharucoBoardSpec(5, 4, 0.03, 0.04)


def test_plate_squares_have_the_square_size():
    plate = SPEC.plate("p", pixels_per_square=50, margin_squares=0.5)
    assert plate.image.shape == (5 * 50 + 50, 7 * 50 + 50)
    assert plate.width == pytest.approx(8 * 0.06) and plate.height == pytest.approx(6 * 0.06)


def test_write_camera_block_round_trip(tmp_path):
    import yaml

    k = CameraIntrinsics(640, 480, 431.5, 432.0, 319.2, 240.1, (0.01, -0.02, 0.0, 0.001, 0.0))
    mount = CameraMount(np.array([0.04, -0.01, 0.08]), _rot_z(np.radians(90)), parent="fr3_link8")
    path = tmp_path / "scenario.yaml"
    path.write_text(
        "name: demo\nsensor:\n  rate: 30.0\n  camera:\n    source: render\n    intrinsics: {fovy: 58.0}\n"
        "    mount: {position: [1.0, 0.0, 1.0], look_at: [0.0, 0.0, 0.0]}\ntasks: []\n"
    )
    block = write_camera_block(path, k, mount)
    doc = yaml.safe_load(path.read_text())
    assert doc["name"] == "demo" and doc["tasks"] == [] and doc["sensor"]["rate"] == 30.0
    cam = doc["sensor"]["camera"]
    assert cam == block and cam["source"] == "render"
    # The blocks are replaced whole: a calibrated camera has no fovy, a rotated mount no look_at
    # (the scenario refuses both at once).
    assert "fovy" not in cam["intrinsics"] and "look_at" not in cam["mount"]
    CameraIntrinsicsSpec(**cam["intrinsics"])
    CameraMountSpec(**cam["mount"])
    assert CameraIntrinsics(**{**cam["intrinsics"], "distortion": tuple(cam["intrinsics"]["distortion"])}) == k
    back = CameraMount(np.array(cam["mount"]["position"]), np.array(cam["mount"]["rotation"]), cam["mount"]["parent"])
    assert back.parent == "fr3_link8"
    assert np.allclose(back.position, mount.position) and np.allclose(back.rotation, mount.rotation)
    # A dict is updated in place, its other keys kept.
    d = {"marker_size": 0.15}
    assert write_camera_block(d, k, mount) is d and d["marker_size"] == 0.15 and d["mount"]["parent"] == "fr3_link8"
    with pytest.raises(SoftprioError, match="no scenario file"):
        write_camera_block(tmp_path / "missing.yaml", k, mount)


def test_the_calibrate_command_writes_the_intrinsics_into_a_scenario(renderer, tmp_path, capsys):
    """`softprio camera calibrate` on a folder of rendered board views: fx within 1 % of the truth,
    written into the scenario's camera block, which then loads."""
    import yaml

    from softprio.cli import main
    from softprio.scenario import load_scenario

    images, _ = _calibration_views(renderer)
    folder = tmp_path / "views"
    folder.mkdir()
    for i, img in enumerate(images):
        cv2.imwrite(str(folder / f"view_{i:02d}.png"), cv2.cvtColor(img, cv2.COLOR_RGB2BGR))
    scene = load_scenario("paper-dynamic-obstacle-camera").model_dump(mode="json", exclude_defaults=True)
    target = tmp_path / "scene.yaml"
    target.write_text(yaml.safe_dump(scene))
    assert main(["camera", "calibrate", str(folder), "--board", "7,5,0.06,0.045", "--write", str(target)]) == 0
    assert "12 of 12 views used" in capsys.readouterr().out
    written = yaml.safe_load(target.read_text())["sensor"]["camera"]["intrinsics"]
    assert abs(written["fx"] / TRUTH.fx - 1) < 0.01 and "fovy" not in written
    loaded = load_scenario(str(target))
    assert loaded.sensor.camera.intrinsics.fx == pytest.approx(written["fx"])
    assert main(["camera", "calibrate", str(folder), "--board", "7x5"]) == 2


def test_the_locate_command_writes_a_fixed_cameras_pose_into_a_scenario(renderer, tmp_path, capsys):
    """`softprio camera locate` on one rendered view of the board at a known pose: the camera's
    position within 5 mm and its orientation within 0.5° of the truth, written as the scenario's
    mount (which then loads and places the camera there)."""
    import yaml
    from scipy.spatial.transform import Rotation

    from softprio.cli import main
    from softprio.perception.setup import mount_from_spec
    from softprio.scenario import load_scenario

    r_wb, p_wb = BOARD_WORLD
    centre = p_wb + r_wb @ np.array([SPEC.size[0] / 2, SPEC.size[1] / 2, 0.0])
    eye = centre - 0.8 * r_wb[:, 2] + np.array([0.05, -0.1, 0.0])
    r_wo = look_at(eye, centre, UP)
    image = tmp_path / "board.png"
    cv2.imwrite(str(image), cv2.cvtColor(renderer.render((r_wo, eye), {"board": SPEC.plate_pose(BOARD_WORLD)}),
                                         cv2.COLOR_RGB2BGR))  # fmt: skip
    target = tmp_path / "scene.yaml"
    target.write_text(yaml.safe_dump(load_scenario("paper-dynamic-obstacle-camera").model_dump(mode="json")))
    pose = ",".join(f"{x:.12g}" for x in (*p_wb, *Rotation.from_matrix(r_wb).as_euler("xyz")))
    argv = [
        "camera",
        "locate",
        str(image),
        "--scenario",
        str(target),
        "--board",
        "7,5,0.06,0.045",
        "--board-pose",
        pose,
    ]
    assert main([*argv, "--write"]) == 0
    assert "reprojection rms" in capsys.readouterr().out
    mount = mount_from_spec(load_scenario(str(target)).sensor.camera.mount)
    assert np.linalg.norm(mount.position - eye) < 5e-3
    assert _angle_deg(mount.rotation, r_wo) < 0.5
    assert main([*argv[:-2], "--board-pose", "0,0,0"]) == 2


def test_the_hand_eye_command_finds_a_flange_camera_from_views_at_known_joint_positions(renderer, tmp_path, capsys):
    """`softprio camera hand-eye` on rendered views of a fixed board from a camera on the UR5's
    tool0 at 10 postures (joints.csv): the camera's place on the flange within 5 mm and 1° of
    the truth, written as the scenario's mount on tool0."""
    import yaml

    from softprio.cli import main
    from softprio.perception.setup import mount_from_spec
    from softprio.robot import Robot
    from softprio.scenario import load_scenario

    robot = Robot.from_name("ur5")
    q0 = np.array([0.0, -1.9, 1.9, -1.57, -1.57, 0.0])
    truth_r, truth_p = _rot_x(np.radians(8.0)) @ _rot_z(np.radians(12.0)), np.array([0.03, -0.02, 0.05])
    tool0 = robot.frame_placement(robot.configuration(q0), "tool0")
    cam_r = np.asarray(tool0.rotation) @ truth_r
    cam_p = np.asarray(tool0.translation) + np.asarray(tool0.rotation) @ truth_p
    # The board 0.6 m along the start view, facing the camera.
    centre = cam_p + 0.6 * cam_r[:, 2]
    r_wb = look_at(cam_p, centre, UP)  # the board frame's z along the view: into the print, facing the camera
    p_wb = centre - r_wb @ np.array([SPEC.size[0] / 2, SPEC.size[1] / 2, 0.0])
    rng = np.random.default_rng(3)
    folder = tmp_path / "views"
    folder.mkdir()
    rows = ["file," + ",".join(f"q{j}" for j in range(6))]
    for k in range(10):
        # Large wrist turns: the offset's error goes as 1 / the rotation between views.
        q = q0 + rng.uniform(-1.0, 1.0, 6) * np.array([0.08, 0.08, 0.08, 0.3, 0.3, 0.4])
        flange = robot.frame_placement(robot.configuration(q), "tool0")
        r_c = np.asarray(flange.rotation) @ truth_r
        p_c = np.asarray(flange.translation) + np.asarray(flange.rotation) @ truth_p
        image = renderer.render((r_c, p_c), {"board": SPEC.plate_pose((r_wb, p_wb))})
        cv2.imwrite(str(folder / f"view_{k}.png"), cv2.cvtColor(image, cv2.COLOR_RGB2BGR))
        rows.append(f"view_{k}.png," + ",".join(repr(float(x)) for x in q))
    (folder / "joints.csv").write_text("\n".join(rows) + "\n")
    target = tmp_path / "scene.yaml"
    target.write_text(yaml.safe_dump(load_scenario("paper-dynamic-obstacle-camera").model_dump(mode="json")))
    argv = ["camera", "hand-eye", str(folder), "--scenario", str(target), "--frame", "tool0",
            "--board", "7,5,0.06,0.045"]  # fmt: skip
    assert main([*argv, "--write"]) == 0
    assert "10 views" in capsys.readouterr().out
    mount = mount_from_spec(load_scenario(str(target)).sensor.camera.mount)
    assert mount.parent == "tool0"
    assert np.linalg.norm(mount.position - truth_p) < 5e-3 and _angle_deg(mount.rotation, truth_r) < 1.0
    assert main([*argv[:5], "--frame", "no_such_frame", "--board", "7,5,0.06,0.045"]) == 2
