"""Camera frame sources: rendered frames of a marker recorded as an image folder and as a video,
read back with the same count, timestamps and images (what the marker detector sees); RGB order;
every malformed recording or device named in its error; the frame thread's counting, pacing,
error limit and stop."""

from __future__ import annotations

import os
import threading
import time
from pathlib import Path

import numpy as np
import pytest

os.environ.setdefault("MUJOCO_GL", "egl")

from softprio.errors import SoftprioError, SoftprioWarning
from softprio.perception.camera import CameraIntrinsics, look_at
from softprio.perception.markers import MarkerDetector, marker_image
from softprio.perception.render import CameraRenderer, Plate
from softprio.perception.sources import (
    DeviceSource,
    Frame,
    FrameThread,
    ImageFolderSource,
    VideoFileSource,
    video_timestamps_path,
    write_image_folder,
    write_video,
)

# softprio's perception modules import OpenCV and MuJoCo only when used: skip here without them.
cv2 = pytest.importorskip("cv2")
pytest.importorskip("mujoco")

MARKER_ID, MARKER_SIZE, FPS, N_FRAMES = 3, 0.15, 10.0, 10


def _plate_rotation(yaw: float) -> np.ndarray:
    """world ← plate of a plate facing the camera at the origin (its face towards −x), turned by
    ``yaw`` [rad] about the world's z."""
    y = np.array([0.0, 0.0, 1.0])
    z = np.array([-np.cos(yaw), -np.sin(yaw), 0.0])
    return np.column_stack((np.cross(y, z), y, z))


@pytest.fixture(scope="module")
def recorded() -> list[Frame]:
    """Rendered frames of marker 3 moving in front of a camera at the origin looking along +x,
    at uneven timestamps [s] (not multiples of 1/FPS, so an exact read-back means something)."""
    img = marker_image(MARKER_ID)
    intrinsics = CameraIntrinsics.from_fovy(640, 480, 58)
    renderer = CameraRenderer(intrinsics, [Plate("m", img, MARKER_SIZE * img.shape[1] / 120)])
    camera = (look_at(np.zeros(3), np.array([1.0, 0.0, 0.0])), np.zeros(3))
    frames = []
    try:
        for k in range(N_FRAMES):
            pose = (_plate_rotation(0.3 * np.sin(k)), np.array([0.9 + 0.05 * k, 0.1 * np.cos(k), 0.05 * np.sin(2 * k)]))
            image = renderer.render(camera=camera, plates={"m": pose})
            frames.append(Frame(image, 0.1 * k + 0.0137 * np.sin(k) + 1e-9 / 3, k))
    finally:
        renderer.close()
    return frames


@pytest.fixture(scope="module")
def original_corners(recorded) -> list[np.ndarray]:
    detector = MarkerDetector()
    out = []
    for frame in recorded:
        found = [d for d in detector.detect(frame.image) if d.marker_id == MARKER_ID]
        assert len(found) == 1, f"marker not found in rendered frame {frame.index}"
        out.append(found[0].corners)
    return out


@pytest.fixture(scope="module")
def video(recorded, tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("video") / "session.avi"
    assert write_video(path, recorded, FPS) == video_timestamps_path(path)
    return path


def _assert_marker_close(frames: list[Frame], original_corners: list[np.ndarray]) -> None:
    detector = MarkerDetector()
    for frame, corners in zip(frames, original_corners, strict=True):
        found = [d for d in detector.detect(frame.image) if d.marker_id == MARKER_ID]
        assert len(found) == 1, f"marker {MARKER_ID} lost in frame {frame.index}"
        assert np.max(np.abs(found[0].corners - corners)) < 1.0, f"frame {frame.index}"


def test_image_folder_round_trip_is_exact(recorded, tmp_path):
    assert write_image_folder(tmp_path / "rec", recorded) == N_FRAMES
    with ImageFolderSource(tmp_path / "rec") as source:
        assert source.clock == "recording" and len(source) == N_FRAMES
        frames = list(source)
        assert source.read() is None  # the end stays the end
    assert source.closed
    assert [f.index for f in frames] == list(range(N_FRAMES))
    assert [f.timestamp for f in frames] == [f.timestamp for f in recorded]  # exact
    for got, want in zip(frames, recorded, strict=True):
        assert got.image.dtype == np.uint8 and got.image.shape == (480, 640, 3)
        np.testing.assert_array_equal(got.image, want.image)
    with pytest.raises(SoftprioError, match="after close"):
        source.read()


def test_video_round_trip_keeps_timestamps_and_markers(recorded, original_corners, video):
    with VideoFileSource(video, timestamps=video_timestamps_path(video)) as source:
        assert source.clock == "recording"
        frames = list(source)
    assert len(frames) == N_FRAMES
    assert [f.index for f in frames] == list(range(N_FRAMES))
    np.testing.assert_allclose([f.timestamp for f in frames], [f.timestamp for f in recorded], rtol=0, atol=1e-6)
    assert all(f.image.shape == (480, 640, 3) and f.image.dtype == np.uint8 for f in frames)
    _assert_marker_close(frames, original_corners)

    with VideoFileSource(video) as source:  # no timestamps file: frame k at k / FPS
        assert source.fps == pytest.approx(FPS)
        stamps = [f.timestamp for f in source]
    np.testing.assert_allclose(stamps, np.arange(N_FRAMES) / FPS, rtol=0, atol=1e-12)


def test_device_source_reads_a_video_url(recorded, original_corners, video):
    with DeviceSource(str(video)) as source:
        assert source.clock == "monotonic"
        assert (source.width, source.height) == (640, 480)
        frames = []
        for _ in range(N_FRAMES):
            before = time.monotonic()
            frame = source.read()
            assert frame is not None and before <= frame.timestamp <= time.monotonic()
            frames.append(frame)
        with pytest.raises(SoftprioError, match=r"session\.avi"):  # a live source has no end: losing it is an error
            source.read()
    assert [f.index for f in frames] == list(range(N_FRAMES))
    assert np.all(np.diff([f.timestamp for f in frames]) > 0)
    _assert_marker_close(frames, original_corners)


def test_rgb_order_is_kept(tmp_path):
    image = np.zeros((48, 64, 3), np.uint8)
    image[8:40, 8:56] = (255, 0, 0)  # red
    frames = [Frame(image, 0.0, 0), Frame(image, 0.05, 1)]
    write_image_folder(tmp_path / "rec", frames)
    write_video(tmp_path / "v.avi", frames, 20.0)
    got = ImageFolderSource(tmp_path / "rec").read()
    np.testing.assert_array_equal(got.image, image)
    patch = VideoFileSource(tmp_path / "v.avi").read().image[16:32, 16:48].astype(int)
    assert patch[..., 0].min() > 200 and patch[..., 1].max() < 60 and patch[..., 2].max() < 60


# --- what a malformed recording or a missing device says ----------------------------------------


def _small_folder(folder: Path, n: int = 3) -> Path:
    frames = [Frame(np.full((12, 16, 3), 40 * k, np.uint8), 0.1 * k, k) for k in range(n)]
    write_image_folder(folder, frames)
    return folder


@pytest.mark.parametrize(
    ("csv_text", "expected"),
    [
        ("name,time\nframe_000000.png,0.0\n", r"timestamps\.csv, line 1: expected the header 'file,timestamp'"),
        ("", r"line 1: .*empty file"),
        ("file,timestamp\nframe_000000.png\n", r"timestamps\.csv, line 2: expected 2 columns"),
        ("file,timestamp\nframe_000000.png,0.0\nframe_000001.png,abc\n", r"line 3: timestamp 'abc' is not a number"),
        ("file,timestamp\nframe_000000.png,0.1\nframe_000001.png,0.1\n", r"line 3: timestamp 0\.1 s does not increase"),
        ("file,timestamp\nframe_000000.png,0.2\nframe_000001.png,0.1\n", r"line 3: .*does not increase"),
        ("file,timestamp\nframe_000000.png,nan\n", r"timestamps\.csv, line 2: timestamp is NaN"),
        ("file,timestamp\nframe_000000.png,inf\n", r"line 2: timestamp inf is not finite"),
        ("file,timestamp\nframe_000000.png,0.0\n\nmissing.png,0.1\n", r"line 4: image .*missing\.png does not exist"),
    ],
)
def test_image_folder_errors_name_the_file_and_line(tmp_path, csv_text, expected):
    folder = _small_folder(tmp_path / "rec")
    (folder / "timestamps.csv").write_text(csv_text)
    with pytest.raises(SoftprioError, match=expected):
        ImageFolderSource(folder)


def test_image_folder_missing_folder_file_and_unreadable_image(tmp_path):
    with pytest.raises(SoftprioError, match=r"image folder .*nowhere does not exist"):
        ImageFolderSource(tmp_path / "nowhere")
    folder = _small_folder(tmp_path / "rec")
    with pytest.raises(SoftprioError, match=r"timestamps file .*other\.csv does not exist"):
        ImageFolderSource(folder, timestamps="other.csv")
    (folder / "frame_000001.png").write_bytes(b"not a png at all")
    source = ImageFolderSource(folder)
    assert source.read().index == 0
    with pytest.raises(SoftprioError, match=r"line 3: image .*frame_000001\.png cannot be read"):
        source.read()
    assert source.read().index == 2  # past the bad frame, as a camera goes on after a dropped one
    assert source.read() is None


def test_video_errors_name_the_path(tmp_path, video):
    with pytest.raises(SoftprioError, match=r"video .*absent\.avi does not exist"):
        VideoFileSource(tmp_path / "absent.avi")
    garbage = tmp_path / "garbage.avi"
    garbage.write_bytes(b"RIFF" + bytes(200))
    with pytest.raises(SoftprioError, match=r"video .*garbage\.avi cannot be opened"):
        VideoFileSource(garbage)

    bad = tmp_path / "bad.csv"
    bad.write_text("frame,timestamp\n0,0.0\n2,0.1\n")
    with pytest.raises(SoftprioError, match=r"bad\.csv, line 3: expected frame 1, got '2'"):
        VideoFileSource(video, timestamps=bad)
    bad.write_text("frame,timestamp\n0,nan\n")
    with pytest.raises(SoftprioError, match=r"bad\.csv, line 2: timestamp is NaN"):
        VideoFileSource(video, timestamps=bad)
    bad.write_text("frame,timestamp\n0,0.0\n1,0.1\n")
    with VideoFileSource(video, timestamps=bad) as source:
        assert source.read().timestamp == 0.0 and source.read().timestamp == 0.1
        with pytest.raises(SoftprioError, match=r"more frames than its timestamps file .*bad\.csv lists \(2\)"):
            source.read()


def test_video_without_frame_rate_needs_timestamps(tmp_path):
    # OpenCV's image-sequence backend states no frame rate (FPS −1), like some streams do.
    folder = _small_folder(tmp_path / "rec")
    pattern = folder / "frame_%06d.png"
    with pytest.raises(SoftprioError, match=r"frame_%06d\.png states no frame rate"):
        VideoFileSource(pattern, backend=cv2.CAP_IMAGES)
    stamps = tmp_path / "stamps.csv"
    stamps.write_text("frame,timestamp\n0,0.5\n1,0.75\n2,1.0\n")
    with VideoFileSource(pattern, timestamps=stamps, backend=cv2.CAP_IMAGES) as source:
        assert [f.timestamp for f in source] == [0.5, 0.75, 1.0]


def test_device_that_does_not_exist_is_named():
    with pytest.raises(SoftprioError, match="camera device 97 cannot be opened"):
        DeviceSource(97)
    with pytest.raises(SoftprioError, match="camera device 97 cannot be opened"):
        DeviceSource("97")  # a digit string is a device index, not a file name


def test_writers_refuse_bad_recordings(tmp_path):
    frame = Frame(np.zeros((8, 8, 3), np.uint8), 0.0, 0)
    with pytest.raises(SoftprioError, match=r"empty\.avi: no frames"):
        write_video(tmp_path / "empty.avi", [], FPS)
    with pytest.raises(SoftprioError, match="fps must be a positive number"):
        write_video(tmp_path / "v.avi", [frame], 0.0)
    with pytest.raises(SoftprioError, match=r"frame 1 has timestamp 0\.0 s, not after"):
        write_image_folder(tmp_path / "rec", [frame, frame])
    with pytest.raises(SoftprioError, match=r"frame 1 is 16×8 px"):
        write_video(tmp_path / "v.avi", [frame, Frame(np.zeros((8, 16, 3), np.uint8), 1.0, 1)], FPS)
    _small_folder(tmp_path / "done")
    with pytest.raises(SoftprioError, match=r"timestamps\.csv exists already"):
        write_image_folder(tmp_path / "done", [frame])
    assert write_image_folder(tmp_path / "done", [frame], overwrite=True) == 1
    with pytest.raises(SoftprioError, match="H×W×3 RGB uint8"):
        Frame(np.zeros((8, 8), np.uint8), 0.0, 0)


# --- the frame thread --------------------------------------------------------------------------


def test_frame_thread_counts_every_frame(recorded, tmp_path):
    write_image_folder(tmp_path / "rec", recorded)
    seen: list[tuple[int, float, str]] = []
    with ImageFolderSource(tmp_path / "rec") as source:
        thread = FrameThread(source, lambda f: seen.append((f.index, f.timestamp, threading.current_thread().name)))
        assert not thread.running and thread.clock == "recording"
        thread.start()
        assert thread.join(timeout=20)
    assert thread.ended and not thread.failed and not thread.running
    assert (thread.frames, thread.errors, thread.last_error) == (N_FRAMES, 0, None)
    assert [s[:2] for s in seen] == [(f.index, f.timestamp) for f in recorded]  # unchanged without realtime
    assert {s[2] for s in seen} == {"softprio-camera"}  # the callback ran in the thread
    with pytest.raises(SoftprioError, match="start"):
        thread.start()


def test_frame_thread_realtime_paces_by_timestamps(recorded, tmp_path):
    write_image_folder(tmp_path / "rec", recorded)
    duration = recorded[-1].timestamp - recorded[0].timestamp
    handed: list[tuple[float, float]] = []
    with ImageFolderSource(tmp_path / "rec") as source:
        thread = FrameThread(source, lambda f: handed.append((f.timestamp, time.monotonic())), realtime=True)
        assert thread.clock == "monotonic"
        t0 = time.monotonic()
        thread.start()
        assert thread.join(timeout=30)
        elapsed = time.monotonic() - t0
    assert thread.frames == N_FRAMES and thread.ended
    assert elapsed >= 0.8 * duration  # no upper bound: the machine is shared
    stamps = np.array([h[0] for h in handed])
    np.testing.assert_allclose(stamps - stamps[0], [f.timestamp - recorded[0].timestamp for f in recorded], atol=1e-9)
    assert all(when >= stamp for stamp, when in handed)  # never handed over before it is due
    assert t0 <= stamps[0]


def test_frame_thread_survives_callback_errors_until_the_limit(recorded, tmp_path):
    write_image_folder(tmp_path / "rec", recorded)

    def every_other(frame: Frame) -> None:
        if frame.index % 2:
            raise RuntimeError(f"bad frame {frame.index}")

    with ImageFolderSource(tmp_path / "rec") as source:
        thread = FrameThread(source, every_other, max_consecutive_errors=2)
        thread.start()
        assert thread.join(timeout=20)
    assert (thread.frames, thread.errors, thread.ended, thread.failed) == (N_FRAMES, N_FRAMES // 2, True, False)
    assert str(thread.last_error) == "bad frame 9"

    def always(frame: Frame) -> None:
        raise ValueError("detector broken")

    with ImageFolderSource(tmp_path / "rec") as source, pytest.warns(SoftprioWarning, match="3 errors in a row"):
        thread = FrameThread(source, always, max_consecutive_errors=3)
        thread.start()
        assert thread.join(timeout=20)
    assert (thread.frames, thread.errors, thread.ended, thread.failed) == (3, 3, False, True)
    assert isinstance(thread.last_error, ValueError)


def test_frame_thread_counts_source_errors(tmp_path):
    folder = _small_folder(tmp_path / "rec")
    (folder / "frame_000001.png").write_bytes(b"truncated")
    with ImageFolderSource(folder) as source:
        seen: list[int] = []
        thread = FrameThread(source, lambda f: seen.append(f.index))
        thread.start()
        assert thread.join(timeout=20)
    assert (thread.frames, thread.errors, thread.ended, seen) == (2, 1, True, [0, 2])
    assert "frame_000001.png" in str(thread.last_error)


def test_frame_thread_stop_joins_during_a_long_gap(tmp_path):
    frames = [Frame(np.zeros((8, 8, 3), np.uint8), t, k) for k, t in enumerate((0.0, 100.0))]
    write_image_folder(tmp_path / "rec", frames)
    first = threading.Event()
    with ImageFolderSource(tmp_path / "rec") as source:
        thread = FrameThread(source, lambda f: first.set(), realtime=True)
        thread.start()
        assert first.wait(timeout=20)
        assert thread.running
        t0 = time.monotonic()
        assert thread.stop(timeout=10)
        assert time.monotonic() - t0 < 10  # the 100 s wait was cut short
    assert not thread.running and thread.frames == 1 and not thread.ended


def test_frame_thread_refuses_realtime_on_a_live_source(video):
    with DeviceSource(str(video)) as source, pytest.raises(SoftprioError, match="realtime pacing is for recordings"):
        FrameThread(source, lambda f: None, realtime=True)
