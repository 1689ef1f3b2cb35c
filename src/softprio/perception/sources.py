"""Camera frame sources: a recorded image folder, a video file or a live device, read through one
interface, and a thread that runs one at the camera's own rate, outside the control tick.

Every source gives :class:`Frame` objects: an RGB image (OpenCV's BGR is converted on reading
and back on writing), the exposure's ``timestamp`` [s] and a 0-based ``index``. A source's
``clock`` says what the timestamps are measured against:

* ``"recording"``: seconds since the recording's start (image folders, video files);
* ``"monotonic"``: :func:`time.monotonic` when the frame was grabbed (live devices), the
  clock a control loop measures its ticks with.

Recording formats (what :func:`write_image_folder` and :func:`write_video` write):

* image folder: one image per frame and ``timestamps.csv`` with the header ``file,timestamp``,
  a file name relative to the folder and a timestamp [s] on each line;
* video file: any file OpenCV decodes, optionally with a CSV of header ``frame,timestamp``
  (frame numbers 0, 1, 2 … in order, timestamps [s]); without it, frame k was exposed at
  k / FPS of the file.

Timestamps must be finite and strictly increasing: a tracker relates each detection to the
robot's state at the exposure time, which a repeated or backwards time would make ambiguous.
"""

from __future__ import annotations

import csv
import math
import threading
import time
import warnings
from abc import ABC, abstractmethod
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass, replace
from pathlib import Path
from types import ModuleType, TracebackType
from typing import Literal, Self

import numpy as np

from softprio.errors import SoftprioError, SoftprioWarning
from softprio.perception.markers import cv2_module

Clock = Literal["recording", "monotonic"]

#: Name of the timestamps file of an image folder.
TIMESTAMPS_FILE = "timestamps.csv"


@dataclass(frozen=True, eq=False)  # eq=False: comparing numpy images with == is ambiguous
class Frame:
    """One camera frame: ``image`` (H×W×3 RGB, uint8), ``timestamp`` [s] of the exposure on
    its source's clock, ``index`` (0-based number of the frame in its source)."""

    image: np.ndarray
    timestamp: float
    index: int

    def __post_init__(self) -> None:
        img = self.image
        if not isinstance(img, np.ndarray) or img.dtype != np.uint8 or img.ndim != 3 or img.shape[2] != 3:
            shape = getattr(img, "shape", None)
            dtype = getattr(img, "dtype", type(img).__name__)
            raise SoftprioError(f"frame {self.index}: the image must be H×W×3 RGB uint8, got shape {shape} {dtype}")
        if not math.isfinite(self.timestamp):
            raise SoftprioError(f"frame {self.index}: timestamp {self.timestamp} s is not finite")


def _to_rgb(cv2: ModuleType, image: np.ndarray) -> np.ndarray:
    """OpenCV's decoded 8-bit image (BGR, grey or BGRA) as RGB."""
    if image.ndim == 2:
        return cv2.cvtColor(image, cv2.COLOR_GRAY2RGB)
    if image.shape[2] == 4:
        return cv2.cvtColor(image, cv2.COLOR_BGRA2RGB)
    return cv2.cvtColor(image, cv2.COLOR_BGR2RGB)


class FrameSource(ABC):
    """A camera's frames, one :meth:`read` at a time.

    ``read()`` returns the next :class:`Frame`, or None once a recording has no more frames; a
    live device has no end and blocks until its next frame. ``clock`` is ``"recording"`` or
    ``"monotonic"`` (see the module's docstring). A source is a context manager that closes it.
    """

    clock: Clock = "recording"
    #: What the error messages call the source (its path or device).
    name: str = "camera"

    def __init__(self) -> None:
        self._closed = False
        self._index = 0

    def read(self) -> Frame | None:
        """The next frame, or None at the end of a recording."""
        if self._closed:
            raise SoftprioError(f"{self.name}: read() after close()")
        return self._read()

    @abstractmethod
    def _read(self) -> Frame | None:
        """The next frame, or None at the end; advances ``self._index`` past what it consumed."""

    def close(self) -> None:
        """Release the file or device; reading afterwards is an error. Closing twice is allowed."""
        self._closed = True

    @property
    def closed(self) -> bool:
        return self._closed

    def __enter__(self) -> Self:
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        self.close()

    def __iter__(self) -> Iterator[Frame]:
        """The remaining frames until the end of the recording."""
        while (frame := self.read()) is not None:
            yield frame


def _read_csv(path: Path, key: str, what: str) -> list[tuple[str, float, int]]:
    """(key cell, timestamp [s], line number) of each row of a ``<key>,timestamp`` CSV file,
    the timestamps checked finite and strictly increasing."""
    if not path.is_file():
        raise SoftprioError(f"{what}: timestamps file {path} does not exist")
    rows: list[tuple[str, float, int]] = []
    try:
        # utf-8-sig: a CSV saved by a spreadsheet starts with a byte-order mark.
        with path.open(newline="", encoding="utf-8-sig") as f:
            reader = csv.reader(f)
            header = next(reader, None)
            if header is None or [c.strip() for c in header] != [key, "timestamp"]:
                raise SoftprioError(f"{path}, line 1: expected the header '{key},timestamp', got "
                                    f"{','.join(header) if header else 'an empty file'!r}")  # fmt: skip
            for row in reader:
                line = reader.line_num
                if not row or all(not c.strip() for c in row):
                    continue
                if len(row) != 2:
                    raise SoftprioError(f"{path}, line {line}: expected 2 columns ({key},timestamp), got {len(row)}")
                cell, text = row[0].strip(), row[1].strip()
                if not cell:
                    raise SoftprioError(f"{path}, line {line}: the {key} column is empty")
                try:
                    t = float(text)
                except ValueError:
                    raise SoftprioError(f"{path}, line {line}: timestamp {text!r} is not a number [s]") from None
                if math.isnan(t):
                    raise SoftprioError(f"{path}, line {line}: timestamp is NaN")
                if not math.isfinite(t):
                    raise SoftprioError(f"{path}, line {line}: timestamp {t} is not finite")
                if rows and t <= rows[-1][1]:
                    raise SoftprioError(f"{path}, line {line}: timestamp {t!r} s does not increase "
                                        f"(line {rows[-1][2]} has {rows[-1][1]!r} s)")  # fmt: skip
                rows.append((cell, t, line))
    except UnicodeDecodeError as exc:
        raise SoftprioError(f"{path}: not a text (UTF-8) CSV file ({exc.reason})") from None
    except csv.Error as exc:
        raise SoftprioError(f"{path}: malformed CSV ({exc})") from None
    return rows


class ImageFolderSource(FrameSource):
    """The frames recorded in ``folder``: the images listed in its timestamps CSV (``file,timestamp``
    header; a relative ``timestamps`` path is taken inside ``folder``), in the file's order.

    The list, the timestamps and that every listed image exists are checked when the source is
    made; an image that OpenCV cannot decode is reported when it is read.
    """

    clock: Clock = "recording"

    def __init__(self, folder: str | Path, timestamps: str | Path = TIMESTAMPS_FILE) -> None:
        super().__init__()
        self._cv2 = cv2_module()
        self.folder = Path(folder)
        self.name = str(self.folder)
        if not self.folder.is_dir():
            raise SoftprioError(f"image folder {self.folder} does not exist or is not a folder")
        self.timestamps_path = self.folder / timestamps  # an absolute path replaces the folder
        rows = _read_csv(self.timestamps_path, "file", f"image folder {self.folder}")
        self._entries: list[tuple[Path, float, int]] = []
        for file, t, line in rows:
            image_path = self.folder / file
            if not image_path.is_file():
                raise SoftprioError(f"{self.timestamps_path}, line {line}: image {image_path} does not exist")
            self._entries.append((image_path, t, line))

    def __len__(self) -> int:
        """Number of frames listed."""
        return len(self._entries)

    @property
    def timestamps(self) -> np.ndarray:
        """Every frame's timestamp [s], in order."""
        return np.array([t for _, t, _ in self._entries])

    def _read(self) -> Frame | None:
        k = self._index
        if k >= len(self._entries):
            return None
        # Past this entry even if it cannot be read: the next read() goes on with the next
        # frame, as a live camera goes on after a dropped one.
        self._index += 1
        path, t, line = self._entries[k]
        # IMREAD_COLOR: grey and 16-bit files come as 8-bit colour, alpha is dropped.
        image = self._cv2.imread(str(path), self._cv2.IMREAD_COLOR)
        if image is None:
            raise SoftprioError(f"{self.timestamps_path}, line {line}: image {path} cannot be read "
                                "(not an image, truncated or an unsupported format)")  # fmt: skip
        return Frame(_to_rgb(self._cv2, image), t, k)


class VideoFileSource(FrameSource):
    """The frames of a video file (``cv2.VideoCapture``), timestamped from a ``frame,timestamp``
    CSV if ``timestamps`` is given, else frame k at k / FPS [s] of the file (an error if the
    file states no positive FPS). ``backend`` is OpenCV's capture API (e.g. ``cv2.CAP_FFMPEG``;
    None lets OpenCV choose).

    A video with more frames than the CSV lists is an error when the first unlisted frame is
    read; one with fewer ends at its last frame.
    """

    clock: Clock = "recording"

    def __init__(self, path: str | Path, timestamps: str | Path | None = None, backend: int | None = None) -> None:
        super().__init__()
        cv2 = self._cv2 = cv2_module()
        self.path = Path(path)
        self.name = f"video {self.path}"
        self._timestamps: list[float] | None = None
        self.timestamps_path = None if timestamps is None else Path(timestamps)
        if self.timestamps_path is not None:
            rows = _read_csv(self.timestamps_path, "frame", self.name)
            for k, (cell, _, line) in enumerate(rows):
                if cell != str(k):
                    raise SoftprioError(f"{self.timestamps_path}, line {line}: expected frame {k}, got {cell!r} "
                                        "(frames are numbered 0, 1, 2 … in order)")  # fmt: skip
            self._timestamps = [t for _, t, _ in rows]
        cap = cv2.VideoCapture(str(self.path)) if backend is None else cv2.VideoCapture(str(self.path), backend)
        if not cap.isOpened():
            cap.release()
            why = "does not exist" if not self.path.exists() else "cannot be opened (not a video OpenCV can decode)"
            raise SoftprioError(f"video {self.path} {why}")
        self._cap = cap
        self.fps = float(cap.get(cv2.CAP_PROP_FPS))
        if self._timestamps is None and not (math.isfinite(self.fps) and self.fps > 0):
            cap.release()
            raise SoftprioError(f"video {self.path} states no frame rate (FPS {self.fps}); "
                                "give its timestamps file (frame,timestamp)")  # fmt: skip

    def _read(self) -> Frame | None:
        ok, image = self._cap.read()
        if not ok or image is None:
            return None
        k = self._index
        if self._timestamps is None:
            t = k / self.fps
        elif k < len(self._timestamps):
            t = self._timestamps[k]
        else:
            raise SoftprioError(f"video {self.path} has more frames than its timestamps file "
                                f"{self.timestamps_path} lists ({len(self._timestamps)})")  # fmt: skip
        self._index += 1
        return Frame(_to_rgb(self._cv2, image), t, k)

    def close(self) -> None:
        self._cap.release()
        super().close()


class DeviceSource(FrameSource):
    """A live camera (``cv2.VideoCapture``): a device index (``0`` is ``/dev/video0``), or a
    URL or path OpenCV opens (an RTSP stream, a file). ``width``, ``height`` [px] and ``fps``
    are requested from the driver, which may choose other values; the ones it reports are
    :attr:`width`, :attr:`height`, :attr:`fps`.

    ``timestamp`` is :func:`time.monotonic` right after ``grab()`` returns, not the exposure:
    it includes the sensor's readout, the transfer and the driver's buffering. Measure that
    delay (e.g. a marker on a moving robot against the robot's own pose) and configure it as
    the sensor's latency. Drivers queue a few frames (V4L2 typically 4): read continuously
    (:class:`FrameThread`) so that ``grab()`` returns the newest one, not one from the queue.

    ``read()`` blocks until the next frame; a failed grab (device unplugged, stream closed)
    raises :class:`~softprio.errors.SoftprioError`, since a live camera has no end.
    """

    clock: Clock = "monotonic"

    def __init__(
        self, device: int | str = 0, width: int | None = None, height: int | None = None, fps: float | None = None
    ) -> None:
        super().__init__()
        cv2 = self._cv2 = cv2_module()
        # "0" from a command line or a scenario file means the device index, not a file named 0.
        self.device: int | str = int(device) if isinstance(device, str) and device.strip().isdigit() else device
        self.name = f"camera device {self.device!r}"
        cap = cv2.VideoCapture(self.device)
        if not cap.isOpened():
            cap.release()
            raise SoftprioError(f"{self.name} cannot be opened (not connected, in use, or no permission)")
        for prop, value in ((cv2.CAP_PROP_FRAME_WIDTH, width), (cv2.CAP_PROP_FRAME_HEIGHT, height),
                            (cv2.CAP_PROP_FPS, fps)):  # fmt: skip
            if value is not None:
                cap.set(prop, float(value))
        self._cap = cap

    @property
    def width(self) -> int:
        """Image width [px] the driver reports."""
        return int(self._cap.get(self._cv2.CAP_PROP_FRAME_WIDTH))

    @property
    def height(self) -> int:
        """Image height [px] the driver reports."""
        return int(self._cap.get(self._cv2.CAP_PROP_FRAME_HEIGHT))

    @property
    def fps(self) -> float:
        """Frame rate [1/s] the driver reports (0 if it does not know)."""
        return float(self._cap.get(self._cv2.CAP_PROP_FPS))

    def _read(self) -> Frame | None:
        if not self._cap.grab():
            raise SoftprioError(f"{self.name}: no frame (grab failed: disconnected or the stream ended)")
        t = time.monotonic()
        ok, image = self._cap.retrieve()
        if not ok or image is None:
            raise SoftprioError(f"{self.name}: a grabbed frame could not be decoded")
        self._index += 1
        return Frame(_to_rgb(self._cv2, image), t, self._index - 1)

    def close(self) -> None:
        self._cap.release()
        super().close()


def _check_increasing(frames: Iterable[Frame], what: str) -> Iterator[Frame]:
    """The frames, checked to be Frames with strictly increasing timestamps as they pass."""
    previous: float | None = None
    for n, frame in enumerate(frames):
        if not isinstance(frame, Frame):
            raise SoftprioError(f"{what}: item {n} is a {type(frame).__name__}, not a Frame")
        if previous is not None and frame.timestamp <= previous:
            raise SoftprioError(f"{what}: frame {n} has timestamp {frame.timestamp!r} s, not after the "
                                f"previous frame's {previous!r} s")  # fmt: skip
        previous = frame.timestamp
        yield frame


def write_image_folder(folder: str | Path, frames: Iterable[Frame], extension: str = "png",
                       overwrite: bool = False) -> int:  # fmt: skip
    """Record ``frames`` (RGB) in ``folder`` as an :class:`ImageFolderSource` reads them: images
    ``frame_000000.<extension>``, … (PNG: lossless) and ``timestamps.csv`` with each frame's
    timestamp [s] (written exactly, so it reads back equal). The folder is made if needed; a
    folder that already holds a recording is refused unless ``overwrite``. Returns the number
    of frames written.
    """
    cv2 = cv2_module()
    folder = Path(folder)
    csv_path = folder / TIMESTAMPS_FILE
    if csv_path.exists() and not overwrite:
        raise SoftprioError(f"{csv_path} exists already: record into a new folder or pass overwrite=True")
    folder.mkdir(parents=True, exist_ok=True)
    ext = extension.lstrip(".")
    n = 0
    # The CSV is written last, whole: a recording cut short by an error has no list to read.
    rows: list[tuple[str, str]] = []
    for n, frame in enumerate(_check_increasing(frames, f"image folder {folder}"), start=1):
        name = f"frame_{n - 1:06d}.{ext}"
        if not cv2.imwrite(str(folder / name), cv2.cvtColor(frame.image, cv2.COLOR_RGB2BGR)):
            raise SoftprioError(f"image {folder / name} could not be written (unsupported extension {ext!r}?)")
        rows.append((name, repr(float(frame.timestamp))))  # repr: the shortest text that reads back equal
    with csv_path.open("w", newline="", encoding="utf-8") as f:
        writer = csv.writer(f, lineterminator="\n")
        writer.writerow(("file", "timestamp"))
        writer.writerows(rows)
    return n


def video_timestamps_path(path: str | Path) -> Path:
    """Where :func:`write_video` puts a video's timestamps: ``<video path>.timestamps.csv``."""
    path = Path(path)
    return path.with_name(path.name + ".timestamps.csv")


def write_video(path: str | Path, frames: Iterable[Frame], fps: float, fourcc: str = "MJPG",
                timestamps: bool = True) -> Path | None:  # fmt: skip
    """Record ``frames`` (RGB, all of one size) as the video ``path`` at ``fps`` [1/s], the
    container's nominal rate, and, if ``timestamps``, each frame's timestamp [s] in
    :func:`video_timestamps_path` (``frame,timestamp`` header) for :class:`VideoFileSource`.
    Returns that CSV's path (None without it).

    ``fourcc`` is the codec: ``"MJPG"`` in an ``.avi`` file is written by every OpenCV build
    (including opencv-python-headless); it is lossy (JPEG), so images read back close to, not
    equal to, the originals.
    """
    cv2 = cv2_module()
    path = Path(path)
    if not (math.isfinite(fps) and fps > 0):
        raise SoftprioError(f"video {path}: fps must be a positive number, got {fps}")
    if len(fourcc) != 4:
        raise SoftprioError(f"video {path}: fourcc must be 4 characters (e.g. 'MJPG'), got {fourcc!r}")
    writer = None
    size: tuple[int, int] | None = None
    rows: list[tuple[int, str]] = []
    try:
        for frame in _check_increasing(frames, f"video {path}"):
            h, w = frame.image.shape[:2]
            if writer is None:
                path.parent.mkdir(parents=True, exist_ok=True)
                writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*fourcc), float(fps), (w, h))
                if not writer.isOpened():
                    raise SoftprioError(f"video {path} cannot be written with codec {fourcc!r} "
                                        "(try 'MJPG' in an .avi file)")  # fmt: skip
                size = (w, h)
            elif (w, h) != size:
                raise SoftprioError(f"video {path}: frame {len(rows)} is {w}×{h} px, the first was "
                                    f"{size[0]}×{size[1]} px; a video has one size")  # fmt: skip
            writer.write(cv2.cvtColor(frame.image, cv2.COLOR_RGB2BGR))
            rows.append((len(rows), repr(float(frame.timestamp))))
    finally:
        if writer is not None:
            writer.release()
    if writer is None:
        raise SoftprioError(f"video {path}: no frames to write (a video's size comes from its first frame)")
    if not timestamps:
        return None
    csv_path = video_timestamps_path(path)
    with csv_path.open("w", newline="", encoding="utf-8") as f:
        out = csv.writer(f, lineterminator="\n")
        out.writerow(("frame", "timestamp"))
        out.writerows(rows)
    return csv_path


class FrameThread:
    """Runs ``source`` in a daemon thread at the source's own pace and calls ``on_frame(frame)``
    for every frame: the place for work on images (marker detection), which must never run
    inside the control tick. The callback runs in this thread; hand its results to the control
    loop through something thread-safe (a lock, a queue, an atomic reference swap).

    ``realtime`` (recordings only) paces the frames by their timestamps against
    :func:`time.monotonic`, so that a recording stands in for a live camera: frame k is handed
    over (t_k − t_0) s after the first, with its ``timestamp`` moved onto the monotonic clock
    (the time it is due) as a :class:`DeviceSource` would stamp it. Frames are never skipped:
    a callback slower than the recording makes the playback fall behind. Without ``realtime``
    a recording is read as fast as the callback allows, timestamps unchanged.

    Errors: an exception raised by the source's ``read()`` or by the callback is counted in
    :attr:`errors` and kept as :attr:`last_error`, and the thread goes on with the next frame;
    after ``max_consecutive_errors`` errors in a row (default 10) with no frame handled in
    between, it stops, with a :class:`~softprio.errors.SoftprioWarning`, and :attr:`failed` set.
    The thread also ends at the end of a recording (:attr:`ended`) or on :meth:`stop`.

    The thread does not close the source: stop the thread, then close the source (a source
    closed while a ``read()`` is under way in the thread is the driver's undefined behaviour).
    """

    def __init__(
        self,
        source: FrameSource,
        on_frame: Callable[[Frame], object],
        *,
        realtime: bool = False,
        max_consecutive_errors: int = 10,
        name: str = "softprio-camera",
    ) -> None:
        if realtime and source.clock != "recording":
            raise SoftprioError(f"{source.name}: realtime pacing is for recordings; a live camera keeps its own pace")
        if max_consecutive_errors < 1:
            raise SoftprioError(f"max_consecutive_errors must be ≥ 1, got {max_consecutive_errors}")
        self.source = source
        self.on_frame = on_frame
        self.realtime = realtime
        self.max_consecutive_errors = int(max_consecutive_errors)
        #: Frames read from the source and handed to ``on_frame`` (whether or not it raised).
        self.frames = 0
        #: Exceptions raised by the source or the callback.
        self.errors = 0
        self.last_error: BaseException | None = None
        #: The source reported the end of its recording.
        self.ended = False
        #: The thread gave up after ``max_consecutive_errors`` errors in a row.
        self.failed = False
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name=name, daemon=True)

    @property
    def clock(self) -> Clock:
        """The clock of the timestamps ``on_frame`` receives."""
        return "monotonic" if self.realtime else self.source.clock

    @property
    def running(self) -> bool:
        """The thread has started and not ended yet."""
        return self._thread.is_alive()

    def start(self) -> None:
        """Start reading (once; a stopped thread is not restarted, make a new one)."""
        if self._thread.ident is not None:
            raise SoftprioError("FrameThread: start() was called already; make a new FrameThread")
        self._thread.start()

    def stop(self, timeout: float | None = 2.0) -> bool:
        """Ask the thread to stop after the frame under way and wait up to ``timeout`` [s] (None:
        as long as it takes) for it. True if it has ended; False if it is still in a callback
        or in a device's blocking read."""
        self._stop.set()
        return self.join(timeout)

    def join(self, timeout: float | None = None) -> bool:
        """Wait up to ``timeout`` [s] for the thread to end on its own (the end of a recording,
        too many errors, a stop). True if it has ended (or never started)."""
        if self._thread.ident is not None:
            self._thread.join(timeout)
        return not self._thread.is_alive()

    def __enter__(self) -> Self:
        self.start()
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        self.stop()

    def _error(self, exc: Exception, consecutive: int) -> bool:
        """Count ``exc``; True if the thread must give up."""
        self.errors += 1
        self.last_error = exc
        if consecutive < self.max_consecutive_errors:
            return False
        self.failed = True
        # A daemon thread's end is silent otherwise; the user would only see the frames stop.
        warnings.warn(f"{self.source.name}: frame thread stopped after {consecutive} errors in a row; "
                      f"the last: {type(exc).__name__}: {exc}", SoftprioWarning, stacklevel=1)  # fmt: skip
        return True

    def _run(self) -> None:
        consecutive = 0
        start_mono: float | None = None
        start_ts = 0.0
        while not self._stop.is_set():
            try:
                frame = self.source.read()
            except Exception as exc:
                consecutive += 1
                if self._error(exc, consecutive):
                    return
                continue
            if frame is None:
                self.ended = True
                return
            if self.realtime:
                if start_mono is None:
                    start_mono, start_ts = time.monotonic(), frame.timestamp
                due = start_mono + (frame.timestamp - start_ts)
                # Waiting on the event rather than sleeping lets stop() cut a long gap short; the
                # loop because a timed wait may wake a little early.
                while (delay := due - time.monotonic()) > 0:
                    if self._stop.wait(delay):
                        return
                frame = replace(frame, timestamp=due)
            self.frames += 1
            try:
                self.on_frame(frame)
            except Exception as exc:
                consecutive += 1
                if self._error(exc, consecutive):
                    return
            else:
                consecutive = 0
