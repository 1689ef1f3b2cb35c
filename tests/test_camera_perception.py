"""The camera pipeline: rendered markers found to within the issue's accuracy, the tracker's
geometry, the blind policy, the camera sensor in an episode (occlusion by the arm included)."""

from __future__ import annotations

import numpy as np
import pytest

cv2 = pytest.importorskip("cv2")
pytest.importorskip("mujoco")

from scipy.spatial.transform import Rotation  # noqa: E402

from softprio.errors import ScenarioError, SoftprioError, StartStateError  # noqa: E402
from softprio.objectives.base import Constraint  # noqa: E402
from softprio.objectives.clearance import Clearance  # noqa: E402
from softprio.perception.blind import BlindGuard, BlindPolicy  # noqa: E402
from softprio.perception.camera import CameraIntrinsics, look_at  # noqa: E402
from softprio.perception.camera_sensor import MARKER_BORDER, MARKER_PIXELS  # noqa: E402
from softprio.perception.markers import Detection, MarkerDetector, marker_image, marker_pose  # noqa: E402
from softprio.perception.render import CameraRenderer, Plate  # noqa: E402
from softprio.perception.tracker import (  # noqa: E402
    MarkerBinding,
    MarkerTracker,
    upright_rotation,
)
from softprio.scene import Scene  # noqa: E402

K = CameraIntrinsics.from_fovy(640, 480, 58.0)
SIZE = 0.16  # the built-in scenes' marker


def marker_plate(marker_id: int, size: float = SIZE) -> Plate:
    img = marker_image(marker_id, MARKER_PIXELS, MARKER_BORDER)
    return Plate("m", img, size * img.shape[1] / MARKER_PIXELS)


def corners_world(rot: np.ndarray, pos: np.ndarray, size: float) -> np.ndarray:
    h = size / 2
    return (pos[:, None] + rot @ np.array([[-h, h, 0], [h, h, 0], [h, -h, 0], [-h, -h, 0]]).T).T


def test_look_at_keeps_the_image_upright():
    """Looking along +x with z up: image right is world −y, image down world −z; a point above
    the axis lands in the image's upper half."""
    r = look_at(np.zeros(3), np.array([1.0, 0.0, 0.0]))
    np.testing.assert_allclose(r, np.column_stack(([0, -1, 0], [0, 0, -1], [1, 0, 0])), atol=1e-12)
    px = K.project((r.T @ np.array([1.0, 0.0, 0.2]))[None])
    assert px[0, 1] < K.cy and abs(px[0, 0] - K.cx) < 1e-9
    with pytest.raises(ValueError, match="parallel"):
        look_at(np.zeros(3), np.array([0.0, 0.0, 1.0]))


def test_rendered_markers_are_found_within_5_mm_median_and_15_mm_p95():
    """40 random poses of a 0.16 m marker at 0.5-1.5 m, tilted up to about 35°, on 640×480 frames:
    found in every one, corners within 1.5 px of the true corners' projection (the renderer's
    geometry checked independently of the pose solver), and positions within the issue's bounds."""
    rng = np.random.default_rng(7)
    renderer = CameraRenderer(K, [marker_plate(11)])
    detector = MarkerDetector()
    cam_r = look_at(np.zeros(3), np.array([1.0, 0.0, 0.0]))
    errors, corner_errors = [], []
    for _ in range(40):
        d = rng.uniform(0.5, 1.5)
        direction = np.array([1.0, rng.uniform(-0.25, 0.25), rng.uniform(-0.18, 0.18)])
        p = d * direction / np.linalg.norm(direction)
        rot = upright_rotation(-p) @ Rotation.from_rotvec(rng.normal(0.0, 0.3, 3)).as_matrix()
        found = detector.detect(renderer.render((cam_r, np.zeros(3)), {"m": (rot, p)}))
        assert [f.marker_id for f in found] == [11]
        truth_px = K.project((cam_r.T @ corners_world(rot, p, SIZE).T).T)
        corner_errors.append(np.abs(found[0].corners - truth_px).max())
        _, p_cm = marker_pose(found[0].corners, SIZE, K)
        errors.append(np.linalg.norm(cam_r @ p_cm - p))
    renderer.close()
    assert max(corner_errors) < 1.5
    assert np.median(errors) <= 0.005
    assert np.percentile(errors, 95) <= 0.015


def test_tracker_places_the_bound_point_by_the_offset_and_refuses_ambiguity():
    """Exact corners (projected) give the bound point to 1e-6 m; an id seen twice in one frame
    is dropped, an unbound one counted; bindings of one id or one name twice are refused."""
    cam = (look_at(np.array([2.0, 0.0, 0.5]), np.array([0.0, 0.0, 0.3])), np.array([2.0, 0.0, 0.5]))
    rot, centre = upright_rotation(np.array([1.0, 0.2, 0.1])), np.array([0.3, -0.1, 0.4])
    offset = np.array([0.02, -0.03, -0.06])
    px = K.project((cam[0].T @ (corners_world(rot, centre, SIZE) - cam[1]).T).T)
    tracker = MarkerTracker([MarkerBinding(4, "agv", "obstacle", SIZE, offset)], K)
    (s,) = tracker.sightings([Detection(4, px), Detection(9, px)], cam)
    np.testing.assert_allclose(s.position, centre + rot @ offset, atol=1e-6)
    np.testing.assert_allclose(s.marker_rotation, rot, atol=1e-6)
    assert tracker.unbound == 1
    assert tracker.sightings([Detection(4, px), Detection(4, px + 1.0)], cam) == []
    with pytest.raises(SoftprioError, match="marker id bound twice"):
        MarkerTracker([MarkerBinding(4, "a", "obstacle", SIZE), MarkerBinding(4, "b", "obstacle", SIZE)], K)
    with pytest.raises(SoftprioError, match="bound name bound twice"):
        MarkerTracker([MarkerBinding(4, "a", "obstacle", SIZE), MarkerBinding(5, "a", "obstacle", SIZE)], K)


def test_blind_guard_grows_each_obstacles_clearance_with_its_own_age_then_holds():
    rows = [Constraint(Clearance("tool0", name), 0.1, 4.0, "inequality", 0.01) for name in ("a", "b")]
    bindings = [MarkerBinding(1, "a", "obstacle", SIZE, max_speed=0.2), MarkerBinding(2, "b", "obstacle", SIZE),
                MarkerBinding(3, "goal", "target", SIZE)]  # fmt: skip
    guard = BlindGuard(rows, bindings, {"goal": "tool0"}, BlindPolicy(hold_age=0.1, stop_age=0.5, step=0.01))
    assert not guard.update({"a": 0.05, "b": 0.0, "goal": 0.0})
    assert [c.inflation for c in rows] == [0.01, 0.01]
    assert not guard.update({"a": 0.234, "b": 0.0, "goal": 0.0})
    # the age rounded up to 10 ms, times the speed, plus the growth's rate fed forward (speed / gain)
    assert rows[0].inflation == pytest.approx(0.01 + 0.2 * 0.24 + 0.2 / 4.0) and rows[1].inflation == 0.01
    assert guard.update({"a": 0.6, "b": 0.0, "goal": 0.0})
    assert not guard.update({"a": 0.0, "b": 0.0, "goal": 0.0})
    assert [c.inflation for c in rows] == [0.01, 0.01]
    assert guard.counts["holds"] == 1 and guard.counts["hold_ticks"] == 1
    scene = Scene({"goal": (np.array([0.5, 0.0, 0.2]), np.array([0.1, 0, 0]))}, {})
    guard.stop_targets(scene, {"goal": 0.6}, lambda frame: np.array([0.1, 0.2, 0.3]))
    np.testing.assert_array_equal(scene.targets["goal"][0], [0.1, 0.2, 0.3])
    np.testing.assert_array_equal(scene.targets["goal"][1], np.zeros(3))
    scene = Scene({"goal": (np.array([0.5, 0.0, 0.2]), np.zeros(3))}, {})
    guard.stop_targets(scene, {"goal": 0.0}, lambda frame: np.zeros(3))
    np.testing.assert_array_equal(scene.targets["goal"][0], [0.5, 0.0, 0.2])
    plain = BlindGuard(rows, bindings, {}, BlindPolicy(lead=False))
    plain.update({"a": 0.234})
    assert rows[0].inflation == pytest.approx(0.01 + 0.2 * 0.24)
    with pytest.raises(ValueError, match="hold_age"):
        BlindPolicy(hold_age=0.6, stop_age=0.5)
    with pytest.raises(ValueError, match="retreat"):
        BlindPolicy(hold="stop")


def _scenario(name: str = "paper-dynamic-obstacle-camera", **changes):
    from softprio.scenario import load_scenario

    sc = load_scenario(name)
    for path, value in changes.items():
        obj = sc
        *parts, last = path.split(".")
        for p in parts:
            obj = obj[int(p)] if p.isdigit() else getattr(obj, p)
        setattr(obj, last, value)
    return sc


def test_camera_scenario_errors_name_the_problem():
    from softprio.scenario import build_episode, validate

    base = _scenario().model_dump()
    bad = {**base, "sensor": {**base["sensor"], "noise_std": 0.002}}
    with pytest.raises(ScenarioError, match="noise_std must be 0 with a camera"):
        validate(bad)
    cam = base["sensor"]["camera"]
    bad = {**base, "sensor": {**base["sensor"], "camera": {**cam, "intrinsics": {"fovy": 58.0, "fx": 400.0}}}}
    with pytest.raises(ScenarioError, match="fovy or fx"):
        validate(bad)
    bad = {
        **base,
        "sensor": {**base["sensor"], "camera": {**cam, "mount": {**cam["mount"], "rotation": np.eye(3).tolist()}}},
    }
    with pytest.raises(ScenarioError, match="look_at or rotation"):
        validate(bad)
    markers = [{**cam["markers"][0], "obstacle": "cart"}]
    with pytest.raises(ScenarioError, match="no obstacle 'cart'"):
        build_episode(validate({**base, "sensor": {**base["sensor"], "camera": {**cam, "markers": markers}}}))
    markers = [{**cam["markers"][0], "obstacle": None, "target": "goal"}]
    with pytest.raises(ScenarioError, match="moving obstacle 'agv' has no marker"):
        build_episode(validate({**base, "sensor": {**base["sensor"], "camera": {**cam, "markers": markers}}}))


def test_a_marker_not_seen_in_the_first_frame_stops_the_start():
    from softprio.runs.runner import run_episode

    sc = _scenario()
    sc.sensor.camera.mount.look_at = [1.2, -3.0, 0.35]  # looking away from the robot and the AGV
    with pytest.raises(StartStateError, match=r"marker 3 .*not seen in the first frame"):
        run_episode(sc)


def test_camera_episodes_are_the_same_however_fast_the_worker_renders():
    """The sensor waits for a frame only when its measurement is due: two runs agree exactly."""
    from softprio.runs.runner import run_episode

    a, b = (run_episode(_scenario(**{"control.duration": 0.6}), checks=False).arrays for _ in range(2))
    for key in ("q", "command", "alpha", "camera_age"):
        np.testing.assert_array_equal(a[key], b[key])


@pytest.mark.slow
def test_the_arm_hiding_the_agv_grows_the_clearance_then_holds_and_stays_clear():
    """With the camera in front of the robot (1.6 m), the wrist hides the AGV's marker for
    seconds: the held estimate's clearance grows, the arm holds after 0.5 s unseen, and the true
    clearance (against the AGV's real path) never goes more than 1 mm inside. The dead stop, on
    the same episode, is at rest while it holds and lets the AGV drive into the resting arm."""
    from softprio.runs.runner import run_episode

    front = {"control.duration": 8.0, "sensor.camera.mount.position": [1.6, -0.4, 0.6],
             "sensor.camera.markers.0.facing": [0.75, -0.1, 0.58]}  # fmt: skip
    res = run_episode(_scenario(**front))
    cam, a = res.summary["camera"], res.arrays
    assert cam["occluded_frames"]["agv"] > 30
    assert cam["holds"] >= 1 and cam["max_inflation_m"] > 0.1
    assert a["camera_inflation"].max() > 0 and a["camera_hold"].any()
    assert cam["detection_error_mm"]["median"] < 10.0
    assert a["margin_true"].min() > -0.001
    brake = run_episode(_scenario(**front, **{"sensor.camera.blind.hold": "brake"}))
    held = brake.arrays["camera_hold"] > 0
    assert np.abs(brake.arrays["v"][held][-1]).max() < 1e-3  # at rest while held
    assert brake.arrays["margin_true"].min() < -0.01


@pytest.mark.slow
def test_paper_dynamic_obstacle_camera_reaches_its_goal_with_every_margin_kept():
    """The built-in scene, 20 s: the arm hides the marker at times, and the tool still ends
    within 20 mm of the goal with the wrist's true clearance kept (no violation beyond 1 mm)."""
    from softprio.runs.runner import run_episode

    s = run_episode(_scenario()).summary
    assert s["camera"]["occluded_frames"]["agv"] > 50
    assert s["objectives"]["distance_tool0_goal"]["final_error"] < 0.02
    assert s["min_margin_m"] > -0.001


def test_the_figure_command_draws_a_camera_frame_beside_the_clearance(tmp_path):
    from softprio.cli import main

    out = tmp_path / "camera.png"
    assert main(["camera", "figure", "paper-dynamic-obstacle-camera", "--at", "0.2", "--duration", "0.4",
                 "--out", str(out), "--quiet"]) == 0  # fmt: skip
    assert out.stat().st_size > 10_000
    assert main(["camera", "figure", "paper-static", "--at", "0.2", "--out", str(out), "--quiet"]) == 2


def _recorded_frames(sc, tmp_path):
    """The frames a rendered run of ``sc`` saw (the same observe calls at the same states), as an
    image folder and a video with their timestamps; and that run's arrays."""
    from softprio.perception.sources import Frame, write_image_folder, write_video
    from softprio.runs.runner import run_episode
    from softprio.scenario import build_episode

    arrays = run_episode(sc, checks=False).arrays
    sensor = build_episode(sc).sensor
    sensor.keep_images = True
    for t, q in zip(arrays["t"], arrays["q"], strict=True):
        sensor.observe(float(t), q)
    sensor.measure(float(arrays["t"][-1]) + 1.0)
    sensor.close()
    frames = [Frame(img, t, k) for k, (t, img) in enumerate(sensor.images)]
    write_image_folder(tmp_path / "frames", frames)
    write_video(tmp_path / "frames.avi", frames, fps=30.0)
    return arrays


def test_a_recorded_folder_replays_the_rendered_run_exactly_and_a_video_in_real_time(tmp_path):
    """One interface for every source: the rendered run's frames, recorded as PNGs and read back
    through an image folder, give the same episode to the last bit; the same frames as an MJPG
    video, played at their own pace beside the real-time loop (a stand-in for a live camera),
    keep the AGV found and the loop's ticks on time."""
    from softprio.realtime import run_connected
    from softprio.runs.runner import run_episode

    sc = _scenario(**{"control.duration": 1.0})
    rendered = _recorded_frames(sc, tmp_path)
    folder = _scenario(**{"control.duration": 1.0, "sensor.camera.source": "folder",
                          "sensor.camera.path": str(tmp_path / "frames")})  # fmt: skip
    replay = run_episode(folder)
    for key in ("q", "command", "alpha", "camera_age"):
        np.testing.assert_array_equal(replay.arrays[key], rendered[key])
    cam = replay.summary["camera"]
    assert (
        cam["frames"] == 29 and cam["source"]["frames_read"] >= 29
    )  # the 30th is due after the end and cam["detections"]["agv"] > 25
    assert cam["detection_error_mm"]["median"] is None  # a recording brings no truth
    video = _scenario(**{"control.duration": 1.0, "sensor.camera.source": "video",
                         "sensor.camera.path": str(tmp_path / "frames.avi"), "connection.type": "plant"})  # fmt: skip
    live = run_connected(video).summary
    assert live["fault"] is None and live["camera"]["detections"]["agv"] > 15
    assert live["camera"]["longest_blind_s"]["agv"] < 0.5


def test_the_rendered_camera_beside_the_real_time_loop_drops_frames_rather_than_queueing_them():
    """On a plant connection (paced at the scene's 100 Hz) the rendered camera's worker runs
    beside the loop: the loop never waits for it, a frame due while the worker is busy is dropped
    and counted, and what arrives is no older than the latency and a few frames."""
    from softprio.realtime import run_connected

    s = run_connected(_scenario(**{"control.duration": 1.5, "connection.type": "plant"})).summary
    cam = s["camera"]
    assert s["fault"] is None and cam["frames"] >= 5 and cam["detections"]["agv"] >= 5
    assert cam["frames"] + cam["dropped_frames"] >= 40  # 45 due in 1.5 s at 30 Hz, each taken or dropped
    assert cam["detection_error_mm"]["median"] < 10.0


def test_a_camera_on_the_flange_places_its_sightings_from_the_arm_at_each_exposure():
    """A camera mounted on tool0, aimed at the AGV from the start posture: as the arm moves,
    each frame is placed from the joint positions it was exposed at, so the AGV's measured position
    stays within millimetres of the truth (placed from the tick before its exposure instead, the
    worst sighting was 20 mm off, the arm turning at about 1.3 rad/s)."""
    from softprio.robot import Robot
    from softprio.runs.runner import run_episode

    sc = _scenario(**{"control.duration": 0.8})
    robot = Robot.from_name("ur5")
    tool = robot.frame_placement(robot.configuration(sc.start.q), "tool0")
    r_wt, p_wt = np.asarray(tool.rotation), np.asarray(tool.translation)
    agv = np.array(sc.world.obstacles["agv"].motion.start)
    sc.sensor.camera.mount.parent = "tool0"
    sc.sensor.camera.mount.position = [0.0, 0.0, 0.0]
    sc.sensor.camera.mount.look_at = None
    sc.sensor.camera.mount.rotation = (r_wt.T @ look_at(p_wt, agv)).tolist()
    sc.sensor.camera.markers[0].facing = (p_wt - agv).tolist()
    res = run_episode(sc)
    cam = res.summary["camera"]
    moved = np.linalg.norm(res.arrays["q"][-1] - res.arrays["q"][0])
    assert moved > 0.2 and cam["detections"]["agv"] >= 5
    assert cam["detection_error_mm"]["max"] < 8.0


def test_no_opengl_context_is_one_line_naming_the_backend(tmp_path):
    """MuJoCo without a usable OpenGL backend (here: MUJOCO_GL set empty, so MuJoCo tries a
    display that is not there) ends the run with one line saying which backend to set."""
    import os
    import subprocess
    import sys

    env = {**os.environ, "MUJOCO_GL": ""}
    env.pop("DISPLAY", None)
    run = subprocess.run([sys.executable, "-m", "softprio", "run", "paper-dynamic-obstacle-camera", "--duration", "0.1",
                          "--out", str(tmp_path), "--quiet"], env=env, capture_output=True, text=True, timeout=300)  # fmt: skip
    assert run.returncode == 2
    assert "could not make an OpenGL context with MUJOCO_GL=''" in run.stderr and "MUJOCO_GL=egl" in run.stderr
