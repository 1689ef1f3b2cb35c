"""The scene as a camera sees it: frames, marker detection off the control tick, and estimates
that know how old they are.

Frames come from one of two kinds of source, through one interface:

- ``render``: frame k is exposed at k / rate [s] (the controller's clock), drawn by MuJoCo from
  the world and the robot's joint positions at that instant (so the arm hides markers as it
  would); a worker thread renders and detects;
- a :class:`~softprio.perception.sources.FrameSource` (an image folder, a video file, a live
  device): a :class:`~softprio.perception.sources.FrameThread` reads it at its own pace and
  detects the markers in each frame as it arrives.

Either way a frame's measurements reach the controller ``latency`` s after its exposure. With
``wait`` (simulation, lock step) the sensor waits for the worker when a frame is due, so an
episode is the same however fast the machine renders; without it (the real-time loop) it takes
what the worker has finished and never blocks the tick. Each bound obstacle and target keeps its
own track of sightings and its own age: a body missed in the last frame is held where it was
last estimated, at rest, and the blind policy (:mod:`softprio.perception.blind`) decides what
that means for the arm.
"""

from __future__ import annotations

import bisect
import concurrent.futures
import queue
import time
from collections import deque
from dataclasses import dataclass, field

import numpy as np

from softprio.errors import ScenarioError, StartStateError
from softprio.perception.camera import CameraIntrinsics, CameraMount
from softprio.perception.markers import MarkerDetector, marker_corners, marker_image
from softprio.perception.render import CameraRenderer, Plate
from softprio.perception.sources import FrameSource, FrameThread
from softprio.perception.tracker import MarkerBinding, MarkerSighting, MarkerTracker, upright_rotation
from softprio.scene import Scene
from softprio.sim.sensor import line_fit
from softprio.sim.world import StaticMotion, World

#: Printed marker: the black square's pixels and the white quiet zone's on each side.
MARKER_PIXELS, MARKER_BORDER = 120, 24


@dataclass
class FrameResult:
    """What one frame gave: its exposure time t [s] (the controller's clock), the bound markers
    kept and those rejected (their sightings in the camera's optical frame), the detection time
    [s]; for a rendered frame also its render time [s], the true position of each bound point
    [m, world] and whether each marker was in view (nothing in front of it considered)."""

    t: float
    seen: dict[str, MarkerSighting]
    rejected: dict[str, MarkerSighting]
    detect_time: float
    render_time: float | None = None
    truth: dict[str, np.ndarray] | None = None
    in_view: dict[str, bool] | None = None


@dataclass
class CameraStats:
    """Counts over a run, per bound name where it says so. ``missed``: frames of a source with no
    truth (a recording, a device) in which the marker was not found."""

    frames: int = 0
    dropped: int = 0
    detections: dict[str, int] = field(default_factory=dict)
    rejected: dict[str, int] = field(default_factory=dict)
    rejected_errors: list[float] = field(default_factory=list)
    reprojections: list[float] = field(default_factory=list)
    occluded: dict[str, int] = field(default_factory=dict)
    out_of_view: dict[str, int] = field(default_factory=dict)
    missed: dict[str, int] = field(default_factory=dict)
    longest_blind: dict[str, float] = field(default_factory=dict)
    errors: list[float] = field(default_factory=list)
    render_times: list[float] = field(default_factory=list)
    detect_times: list[float] = field(default_factory=list)

    def summary(self) -> dict:
        err = np.asarray(self.errors) * 1e3
        ms = np.asarray(self.detect_times) * 1e3

        def stat(a, f):
            return float(f(a)) if a.size else None

        return {
            "frames": self.frames,
            "dropped_frames": self.dropped,
            "detections": dict(self.detections),
            "rejected_detections": dict(self.rejected),
            "occluded_frames": dict(self.occluded),
            "out_of_view_frames": dict(self.out_of_view),
            "missed_frames": dict(self.missed),
            "longest_blind_s": {k: round(v, 6) for k, v in self.longest_blind.items()},
            "detection_error_mm": {
                "median": stat(err, np.median),
                "p95": stat(err, lambda a: np.percentile(a, 95)),
                "max": stat(err, np.max),
            },
            "rejected_error_mm": {"median": stat(np.asarray(self.rejected_errors) * 1e3, np.median)},
            "reprojection_px": {
                "median": stat(np.asarray(self.reprojections), np.median),
                "max": stat(np.asarray(self.reprojections), np.max),
            },
            "detection_time_ms": {"median": stat(ms, np.median), "max": stat(ms, np.max)},
            "render_time_ms": {"median": stat(np.asarray(self.render_times) * 1e3, np.median)},
        }


class CameraSceneSensor:
    """Measures the bound obstacles and targets through marker detection (see the module's note).

    Args:
        world: the world (rendered by a ``render`` source; the truth detection errors are
            measured against there); its static, unbound obstacles and targets are taken as known.
        robot: the robot (drawn by a ``render`` source; its kinematics place a camera mounted on
            one of its frames).
        intrinsics, mount: the camera; a mount on a robot frame moves with the arm (placed at each
            frame's exposure from the joint positions :meth:`observe` was given).
        bindings: the markers and what they are fixed to; every moving obstacle and target needs
            one. A rendered marker is drawn at its binding's rotation, or facing the camera at
            t = 0 when the binding has none.
        rate: a ``render`` source's frame rate [Hz]; latency: exposure to measurement [s].
        estimator, window: ``last`` (last sighting, velocity by finite differences) or
            ``linear_fit`` over the last ``window`` sightings of each name.
        max_reprojection_px: a detection whose corners lie further [px] from the square its
            pose projects to is rejected (counted): a marker partly hidden by the arm detects as
            a quadrilateral no square makes, and its pose is off by centimetres.
        frames: ``"render"`` or a frame source.
        wait: wait for a due frame's detection (lock step) or take only what is ready (real time).
        clock_origin: for a source on the monotonic clock (a live device, a paced recording), the
            :func:`time.monotonic` value that is the controller's t = 0 (:meth:`start` sets it).
    """

    ideal = False
    needs_robot_state = True

    def __init__(
        self,
        world: World,
        robot,
        intrinsics: CameraIntrinsics,
        mount: CameraMount,
        bindings: list[MarkerBinding],
        rate: float = 30.0,
        latency: float = 0.0,
        estimator: str = "last",
        window: int = 6,
        dictionary_name: str = "4X4_50",
        max_reprojection_px: float = 1.0,
        frames: str | FrameSource = "render",
        wait: bool = True,
        q0: np.ndarray | None = None,
    ) -> None:
        if not rate > 0 or latency < 0:
            raise ScenarioError(f"camera: rate must be > 0 Hz and latency ≥ 0 s, got {rate} and {latency}")
        if estimator not in ("last", "linear_fit") or window < 2:
            raise ScenarioError("camera: estimator must be 'last' or 'linear_fit', with window ≥ 2")
        names = {b.name: b for b in bindings}
        for b in bindings:
            group = world.obstacles if b.kind == "obstacle" else world.targets
            if b.name not in group:
                raise ScenarioError(f"camera marker {b.marker_id}: the world has no {b.kind} {b.name!r} "
                                    f"(it has {sorted(group)})")  # fmt: skip
        for kind, group in (("obstacle", world.obstacles), ("target", world.targets)):
            for name, thing in group.items():
                motion = thing.motion if kind == "obstacle" else thing
                if name not in names and not isinstance(motion, StaticMotion):
                    raise ScenarioError(
                        f"camera: the moving {kind} {name!r} has no marker bound to it; bind one in "
                        "sensor.camera.markers (only static ones may go unseen, as known)"
                    )
        if not (isinstance(frames, FrameSource) or frames == "render"):
            raise ScenarioError(f"camera: frames must be 'render' or a FrameSource, got {frames!r}")
        self.world, self.robot = world, robot
        self.intrinsics, self.mount = intrinsics, mount
        self.bindings = list(bindings)
        self._binding = names
        self.rate, self.latency = float(rate), float(latency)
        self.estimator, self.window = estimator, int(window)
        self.tracker = MarkerTracker(self.bindings, intrinsics)
        self.detector_name = dictionary_name
        self.max_reprojection_px = float(max_reprojection_px)
        self.frames, self.wait = frames, bool(wait)
        self.rendered = frames == "render"
        plates = []
        for b in self.bindings:
            img = marker_image(b.marker_id, MARKER_PIXELS, MARKER_BORDER, dictionary_name)
            plates.append(Plate(b.name, img, b.size * img.shape[1] / MARKER_PIXELS))
        obstacles = {n: o.geometry for n, o in world.obstacles.items()}
        self._renderer_args = (intrinsics, plates, robot, obstacles)
        truth = world.scene(0.0)
        self._history: list[tuple[float, np.ndarray]] = []  # (t, q) for a camera on the robot
        if q0 is not None:
            self._history.append((0.0, np.array(q0, dtype=float)))
        cam0 = self.camera_pose(q0)
        self.plate_rotations = {}
        for b in self.bindings:  # a rendered marker without a known mounting faces the camera at t = 0
            known = b.rotation
            self.plate_rotations[b.name] = upright_rotation(cam0[1] - self._truth(truth, b)) if known is None else known
        self._executor = None
        self._local = None  # the worker's renderer and detector, made in its thread
        self._pending: deque[tuple[float, concurrent.futures.Future]] = deque()
        self._next_frame = 0
        self._thread: FrameThread | None = None
        self._queue: queue.Queue[FrameResult] = queue.Queue()
        self._lookahead: FrameResult | None = None
        self.clock_origin = 0.0
        self._thread_clock = "recording"
        self._tracks: dict[str, deque[tuple[float, np.ndarray]]] = {b.name: deque(maxlen=max(2, window))
                                                                      for b in self.bindings}  # fmt: skip
        self._last_seen: dict[str, float] = {}
        zeros = {b.name: 0 for b in self.bindings}
        self.stats = CameraStats(detections=dict(zeros), rejected=dict(zeros), occluded=dict(zeros),
                                 out_of_view=dict(zeros), missed=dict(zeros),
                                 longest_blind={b.name: 0.0 for b in self.bindings})  # fmt: skip
        #: Rendered frames kept (with keep_images set) as (t, image), for figures.
        self.keep_images = False
        self.images: list[tuple[float, np.ndarray]] = []

    # ------------------------------------------------------------------ geometry
    @staticmethod
    def _truth(scene: Scene, b: MarkerBinding) -> np.ndarray:
        return np.asarray((scene.obstacles if b.kind == "obstacle" else scene.targets)[b.name][0], dtype=float)

    def camera_pose(self, q: np.ndarray | None) -> tuple[np.ndarray, np.ndarray]:
        """(rotation world ← optical, position [m]) of the camera at joint positions q."""
        if self.mount.parent == "world":
            return self.mount.in_world()
        if q is None:
            raise StartStateError(f"camera on {self.mount.parent!r}: the robot's joint positions are needed")
        placement = self.robot.frame_placement(q, self.mount.parent)
        return self.mount.in_world((np.asarray(placement.rotation), np.asarray(placement.translation)))

    def _q_at(self, t: float) -> np.ndarray | None:
        """The joint positions :meth:`observe` was given first at or after t [s] (the last ones if
        none is that late): a rendered frame was drawn with exactly those, a live frame's
        exposure lies within a tick of them."""
        h = self._history
        if not h:
            return None
        k = bisect.bisect_left(h, t - 1e-12, key=lambda e: e[0])
        return h[min(k, len(h) - 1)][1]

    def marker_poses(self, scene: Scene) -> dict[str, tuple[np.ndarray, np.ndarray]]:
        """The true pose of each marker (rotation world ← marker, centre [m]) in ``scene``."""
        out = {}
        for b in self.bindings:
            r = self.plate_rotations[b.name]
            out[b.name] = (r, self._truth(scene, b) - r @ b.offset)
        return out

    def _in_view(self, camera, pose, b: MarkerBinding) -> bool:
        """Would the marker be seen if nothing hid it: its corners in front of the camera, in the
        image, its face towards the camera."""
        r_wc, p_wc = camera
        r, p = pose
        if np.dot(r[:, 2], p_wc - p) <= 0:
            return False
        cam = r_wc.T @ (p[:, None] + r @ marker_corners(b.size).T - p_wc[:, None])
        if np.any(cam[2] <= 0.05):
            return False
        px = self.intrinsics.project(cam.T)
        return bool(np.all((px[:, 0] >= 0) & (px[:, 0] <= self.intrinsics.width - 1)
                           & (px[:, 1] >= 0) & (px[:, 1] <= self.intrinsics.height - 1)))  # fmt: skip

    # ------------------------------------------------------------------ the workers
    def _detect(self, t: float, image: np.ndarray, detector: MarkerDetector) -> FrameResult:
        """Markers of one frame exposed at t [s], in the optical frame (placed in the world when
        the frame is taken: the camera's pose then may depend on joint positions not known yet)."""
        t0 = time.perf_counter()
        sightings = self.tracker.sightings(detector.detect(image), (np.eye(3), np.zeros(3)))
        kept = {s.name: s for s in sightings if s.reprojection_px <= self.max_reprojection_px}
        rejected = {s.name: s for s in sightings if s.name not in kept}
        return FrameResult(t, kept, rejected, time.perf_counter() - t0)

    def _render_and_detect(self, t: float, q: np.ndarray | None, scene: Scene) -> FrameResult:
        if self._local is None:
            self._local = (CameraRenderer(*self._renderer_args), MarkerDetector(self.detector_name))
        renderer, detector = self._local
        camera = self.camera_pose(q)
        poses = self.marker_poses(scene)
        t0 = time.perf_counter()
        image = renderer.render(camera, poses, q, {n: np.asarray(p) for n, (p, _) in scene.obstacles.items()})
        render_time = time.perf_counter() - t0
        result = self._detect(t, image, detector)
        result.render_time = render_time
        result.truth = {b.name: self._truth(scene, b) for b in self.bindings}
        result.in_view = {b.name: self._in_view(camera, poses[b.name], b) for b in self.bindings}
        if self.keep_images:
            self.images.append((t, image))
        return result

    def _on_frame(self, frame) -> None:
        if self._local is None:
            self._local = (None, MarkerDetector(self.detector_name))
        t = frame.timestamp - (self.clock_origin if self._thread_clock == "monotonic" else 0.0)
        self._queue.put(self._detect(t, frame.image, self._local[1]))

    def start(self, clock_origin: float | None = None) -> None:
        """Start reading a frame source (a ``render`` source needs no start); ``clock_origin``:
        the :func:`time.monotonic` value that is t = 0 for a monotonic-clock source (default:
        now). A recording read in real time (``wait`` off) is paced by its timestamps."""
        if self.rendered or self._thread is not None:
            return
        self.clock_origin = time.monotonic() if clock_origin is None else float(clock_origin)
        self._thread = FrameThread(self.frames, self._on_frame,
                                   realtime=not self.wait and self.frames.clock == "recording")  # fmt: skip
        self._thread_clock = self._thread.clock
        self._thread.start()

    def observe(self, t: float, q: np.ndarray) -> None:
        """Give the robot's joint positions q at time t [s] (the true ones in simulation): a
        ``render`` source exposes every frame due by t with the arm there; a camera on the robot
        is placed from them."""
        if self.mount.parent != "world":
            self._history.append((t, np.array(q, copy=True)))
            if len(self._history) > 4096:  # a few seconds at 1 kHz: frames older than that are taken
                del self._history[:2048]
        if not self.rendered:
            if self._thread is None:
                self.start()
            return
        if self._executor is None:
            self._executor = concurrent.futures.ThreadPoolExecutor(1, thread_name_prefix="softprio-camera")
        while self._next_frame / self.rate <= t + 1e-12:
            tf = self._next_frame / self.rate
            self._next_frame += 1
            if not self.wait and self._pending and not self._pending[-1][1].done():
                # Real time: the worker is still on a frame; a camera whose reader is busy drops
                # frames rather than queueing them (a queue would only age every measurement).
                self.stats.dropped += 1
                continue
            self._pending.append((tf, self._executor.submit(self._render_and_detect, tf, np.array(q, copy=True),
                                                            self.world.scene(tf))))  # fmt: skip

    def _take(self, result: FrameResult) -> None:
        """Place one frame's sightings in the world and add them to the tracks."""
        st = self.stats
        st.frames += 1
        st.detect_times.append(result.detect_time)
        if result.render_time is not None:
            st.render_times.append(result.render_time)
        r_wc, p_wc = self.camera_pose(self._q_at(result.t))

        def world(s: MarkerSighting) -> np.ndarray:
            return self._binding[s.name].place(r_wc @ s.marker_rotation, p_wc + r_wc @ s.marker_position)

        for name, s in result.seen.items():
            p = world(s)
            self._tracks[name].append((result.t, p))
            self._last_seen[name] = result.t
            st.detections[name] += 1
            st.reprojections.append(s.reprojection_px)
            if result.truth is not None:
                st.errors.append(float(np.linalg.norm(p - result.truth[name])))
        for name, s in result.rejected.items():
            st.rejected[name] += 1
            if result.truth is not None:
                st.rejected_errors.append(float(np.linalg.norm(world(s) - result.truth[name])))
        for b in self.bindings:
            if b.name in result.seen:
                continue
            if result.in_view is None:
                st.missed[b.name] += 1
            elif b.name in result.rejected or result.in_view[b.name]:
                st.occluded[b.name] += 1  # seen in part or not at all while in view: something in front
            else:
                st.out_of_view[b.name] += 1

    def _collect(self, t: float, first: bool) -> None:
        """Take every frame whose measurements are due by t [s]."""
        due = t - self.latency + 1e-12
        if self.rendered:
            while self._pending and (first or self._pending[0][0] <= due):
                if not (self.wait or first or self._pending[0][1].done()):
                    break
                self._take(self._pending.popleft()[1].result())
                first = False
            return
        while True:
            if self._lookahead is None:
                try:
                    block = self.wait or first
                    self._lookahead = self._queue.get(timeout=0.05) if block else self._queue.get_nowait()
                except queue.Empty:
                    if (self.wait or first) and self._thread is not None and self._thread.running:
                        continue
                    if first:
                        raise StartStateError(f"camera: {self.frames.name} gave no frame") from None
                    return
            if not (first or self._lookahead.t <= due):
                return
            self._take(self._lookahead)
            self._lookahead = None
            first = False

    def measure(self, t: float) -> Scene:
        """The scene the controller sees at time t [s] (t non-decreasing; call :meth:`observe`
        for t first). Raises :class:`~softprio.errors.StartStateError` if a bound marker is not
        seen in the first frame: nothing would say where its body is."""
        first = self.stats.frames == 0
        self._collect(t, first)
        if first:
            missing = [b for b in self.bindings if b.name not in self._last_seen]
            if missing:
                b = missing[0]
                raise StartStateError(f"camera: marker {b.marker_id} ({b.kind} {b.name!r}) is not seen in the "
                                      "first frame; aim the camera at it or move it into view")  # fmt: skip
        longest = self.stats.longest_blind
        for name, seen in self._last_seen.items():
            longest[name] = max(longest[name], t - seen)
        out = self.world.scene(t)  # static, unbound ones as known; the bound ones replaced below
        for b in self.bindings:
            group = out.obstacles if b.kind == "obstacle" else out.targets
            group[b.name] = self._estimate(self._tracks[b.name], t)
        return out

    def _estimate(self, track, t: float) -> tuple[np.ndarray, np.ndarray]:
        if len(track) < 2:
            return track[-1][1].copy(), np.zeros(3)
        # A body missed in the last frame is held where it was last estimated, at rest: where it
        # may have gone since is the blind policy's inflation (any direction), not a guess.
        fresh = t - track[-1][0] <= self.latency + 1.5 / self.rate
        if self.estimator == "linear_fit":
            times = np.array([ts for ts, _ in track])
            ps = np.array([p for _, p in track])
            p, v = line_fit(times, ps, min(t, times[-1] + self.latency + 1.0 / self.rate))
            return (p, v) if fresh else (p, np.zeros(3))
        (t0, p0), (t1, p1) = track[-2], track[-1]
        return p1.copy(), (p1 - p0) / (t1 - t0) if fresh else np.zeros(3)

    def ages(self, t: float) -> dict[str, float]:
        """How old [s] each bound name's newest sighting is at time t."""
        return {name: max(0.0, t - seen) for name, seen in self._last_seen.items()}

    def age(self, t: float) -> float:
        """The oldest of :meth:`ages` (0 before any frame)."""
        return max(self.ages(t).values(), default=0.0)

    def close(self) -> None:
        """Stop the workers (a render worker after the frames it has) and free the renderer."""
        if self._thread is not None:
            self._thread.stop()
        if self._executor is not None:

            def free():
                if self._local is not None and self._local[0] is not None:
                    self._local[0].close()
                self._local = None

            self._executor.submit(free).result()
            self._executor.shutdown(wait=True)
            self._executor = None

    def summary(self) -> dict:
        """The run's camera counts (:class:`CameraStats`)."""
        out = self.stats.summary()
        if self._thread is not None:
            out["source"] = {"name": self.frames.name, "frames_read": self._thread.frames,
                             "errors": self._thread.errors, "failed": self._thread.failed}  # fmt: skip
        return out
