"""``softprio camera …``: a camera run's figure, and calibration into a scenario's camera block
(intrinsics from board views, a fixed camera's pose from one view, a robot-held camera's pose
from views at known joint positions). Errors are :class:`~softprio.errors.SoftprioError`: the
command line prints them in one line and exits with 2."""

from __future__ import annotations

import argparse
import csv
from pathlib import Path

import numpy as np

from softprio.errors import SoftprioError

BOARD_HELP = "SQUARES_X,SQUARES_Y,SQUARE_M,MARKER_M, e.g. 7,5,0.06,0.045"


def _board(args: argparse.Namespace):
    """The ChArUco board the options name."""
    from softprio.perception.calibration import CharucoBoardSpec

    try:
        sx, sy, square, marker = (float(x) for x in args.board.split(","))
    except ValueError:
        raise SoftprioError(f"--board wants {BOARD_HELP}; got {args.board!r}") from None
    return CharucoBoardSpec(int(sx), int(sy), square, marker, args.dictionary)


def _camera_scenario(path: str):
    """The scenario file's scenario and its camera's intrinsics (which calibration needs)."""
    from softprio.perception.setup import intrinsics_from_spec
    from softprio.scenario import load_scenario

    scenario = load_scenario(path)
    if scenario.sensor.camera is None:
        raise SoftprioError(f"{path} has no sensor.camera (its intrinsics are needed)")
    return scenario, intrinsics_from_spec(scenario.sensor.camera.intrinsics)


def _rgb(path: Path) -> np.ndarray:
    from softprio.perception.markers import cv2_module

    cv2 = cv2_module()
    image = cv2.imread(str(path))
    if image is None:
        raise SoftprioError(f"cannot read the image {path}")
    return cv2.cvtColor(image, cv2.COLOR_BGR2RGB)


def camera_figure(args: argparse.Namespace) -> int:
    from softprio.perception.figure import camera_figure as draw
    from softprio.runs.runner import run_episode
    from softprio.scenario import build_episode, load_scenario

    scenario = load_scenario(args.scenario)
    if args.duration is not None:
        scenario.control.duration = args.duration
    if scenario.sensor.camera is None:
        raise SoftprioError(f"scenario {scenario.name!r} has no sensor.camera")
    result = run_episode(scenario, progress=not args.quiet)
    path = draw(result, build_episode(scenario), args.at, args.out)
    cam = result.summary["camera"]
    print(f"wrote {path}; frames {cam['frames']}, detections {cam['detections']}, "
          f"occluded {cam['occluded_frames']}, holds {cam['holds']}")  # fmt: skip
    return 0


def camera_calibrate(args: argparse.Namespace) -> int:
    import yaml

    from softprio.perception.calibration import calibrate_intrinsics, write_camera_block
    from softprio.perception.camera import CameraMount

    board = _board(args)
    files = sorted(p for p in Path(args.images).iterdir() if p.suffix.lower() in (".png", ".jpg", ".jpeg", ".bmp"))
    intrinsics, rms, used = calibrate_intrinsics([_rgb(f) for f in files], board)
    print(f"{len(used)} of {len(files)} views used, reprojection rms {rms:.3f} px")
    print(f"fx {intrinsics.fx:.2f}  fy {intrinsics.fy:.2f}  cx {intrinsics.cx:.2f}  cy {intrinsics.cy:.2f} px; "
          f"distortion {[round(d, 5) for d in intrinsics.distortion]}")  # fmt: skip
    if args.write:
        # The intrinsics only: the mount already in the file is kept when there is one.
        raw = yaml.safe_load(Path(args.write).read_text()) or {}
        mount = ((raw.get("sensor") or {}).get("camera") or {}).get("mount")
        block = write_camera_block({}, intrinsics, CameraMount(np.zeros(3), np.eye(3)))
        raw.setdefault("sensor", {}).setdefault("camera", {})["intrinsics"] = block["intrinsics"]
        if mount is None:
            print("note: the file has no sensor.camera.mount yet; add one (position and look_at or rotation)")
        Path(args.write).write_text(yaml.safe_dump(raw, sort_keys=False))
        print(f"wrote sensor.camera.intrinsics into {args.write}")
    return 0


def camera_locate(args: argparse.Namespace) -> int:
    from scipy.spatial.transform import Rotation

    from softprio.perception.calibration import camera_to_world, write_camera_block
    from softprio.perception.camera import CameraMount

    board = _board(args)
    try:
        pose = [float(x) for x in args.board_pose.split(",")]
    except ValueError:
        pose = []
    if len(pose) != 6:
        raise SoftprioError(f"--board-pose wants X,Y,Z,ROLL,PITCH,YAW [m, rad]; got {args.board_pose!r}")
    _, intrinsics = _camera_scenario(args.scenario)
    board_pose = (Rotation.from_euler("xyz", pose[3:]).as_matrix(), pose[:3])
    rotation, position, rms = camera_to_world(_rgb(Path(args.image)), intrinsics, board, board_pose)
    print(f"camera at {[round(float(x), 4) for x in position]} m in the world, reprojection rms {rms:.3f} px")
    if args.write:
        write_camera_block(args.scenario, intrinsics, CameraMount(position, rotation))
        print(f"wrote sensor.camera.intrinsics and mount into {args.scenario}")
    return 0


def camera_hand_eye(args: argparse.Namespace) -> int:
    from softprio.perception.calibration import hand_eye, write_camera_block
    from softprio.perception.camera import CameraMount
    from softprio.scenario.build import build_robot

    board = _board(args)
    scenario, intrinsics = _camera_scenario(args.scenario)
    robot = build_robot(scenario.robot)
    robot.frame_id(args.frame)  # an unknown frame is named here, before any image is read
    folder = Path(args.images)
    joints = folder / "joints.csv"
    if not joints.is_file():
        raise SoftprioError(f"{joints} is missing (a row per image: file, then the joint positions [rad] when it was "
                            "taken)")  # fmt: skip
    flange, images = [], []
    with joints.open(newline="") as f:
        for line, row in enumerate(csv.reader(f), start=1):
            if line == 1 and row and row[0] == "file":
                continue
            try:
                q = robot.configuration(np.array([float(x) for x in row[1:]]))
                images.append(_rgb(folder / row[0]))
            except (ValueError, SoftprioError) as exc:
                raise SoftprioError(f"{joints} line {line}: {exc}") from exc
            placement = robot.frame_placement(q, args.frame)
            flange.append((np.asarray(placement.rotation), np.asarray(placement.translation)))
    rotation, position = hand_eye(flange, images, intrinsics, board)
    print(f"camera on {args.frame} at {[round(float(x), 4) for x in position]} m in its frame ({len(images)} views)")
    if args.write:
        write_camera_block(args.scenario, intrinsics, CameraMount(position, rotation, args.frame))
        print(f"wrote sensor.camera.intrinsics and mount into {args.scenario}")
    return 0


def _board_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--board", required=True, help=BOARD_HELP)
    p.add_argument("--dictionary", default="5X5_100", help="the board's ArUco dictionary (default 5X5_100)")


def add_camera_commands(sub) -> None:
    """``softprio camera figure | calibrate | locate | hand-eye`` on the command line's subparsers."""
    cam = sub.add_parser("camera", help="the marker camera: a run's frame and clearance figure; calibration")
    cam_sub = cam.add_subparsers(dest="camera_command", required=True)
    fig = cam_sub.add_parser("figure", help="run a camera scenario; draw the frame at --at beside its clearance")
    fig.add_argument("scenario", help="built-in name or YAML file with sensor.camera")
    fig.add_argument("--at", type=float, required=True, help="[s] the frame to draw")
    fig.add_argument("--duration", type=float, help="[s] run this long instead of the scenario's duration")
    fig.add_argument("--out", default="runs/camera.png", help="the figure's file (default runs/camera.png)")
    fig.add_argument("--quiet", action="store_true")
    fig.set_defaults(func=camera_figure)
    cal = cam_sub.add_parser("calibrate", help="camera intrinsics from images of a ChArUco board")
    cal.add_argument("images", help="a folder of images (png, jpg) of the board")
    _board_options(cal)
    cal.add_argument("--write", metavar="SCENARIO", help="write the intrinsics into this scenario file's camera")
    cal.set_defaults(func=camera_calibrate)
    loc = cam_sub.add_parser("locate", help="a fixed camera's pose in the world from one image of a ChArUco board")
    loc.add_argument("image", help="an image of the board at a known pose")
    loc.add_argument("--scenario", required=True, help="the scenario file whose camera took it (its intrinsics)")
    _board_options(loc)
    loc.add_argument("--board-pose", required=True, help="X,Y,Z,ROLL,PITCH,YAW [m, rad]: the board frame in the world")
    loc.add_argument("--write", action="store_true", help="write the camera's mount into the scenario file")
    loc.set_defaults(func=camera_locate)
    he = cam_sub.add_parser("hand-eye", help="a camera on the robot: its pose in a robot frame from views of a board")
    he.add_argument("images", help="a folder of board views and joints.csv (file, joint positions [rad] per view)")
    he.add_argument("--scenario", required=True, help="the scenario file (its robot, and its camera's intrinsics)")
    he.add_argument("--frame", required=True, help="the robot frame the camera is fixed to, e.g. tool0")
    _board_options(he)
    he.add_argument("--write", action="store_true", help="write the camera's mount into the scenario file")
    he.set_defaults(func=camera_hand_eye)
