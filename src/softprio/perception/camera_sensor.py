"""The scene as a camera sees it: rendered frames, marker detection off the control tick, and
estimates that know how old they are.

Each frame is exposed at k / rate [s] (simulation time), rendered from the true world and the
robot's true joint positions at that instant (so the arm hides markers as it would), and handed
to a worker thread that detects the markers and turns them into world positions. A frame's
measurements become visible ``latency`` s after its exposure; in simulation the sensor waits for
the worker only then, so an episode is the same however fast the machine renders. Each bound
obstacle and target keeps its own track of sightings and its own age: a marker that is not
seen leaves its last estimate held (its velocity is not extrapolated past the last sighting).
"""

from __future__ import annotations

import concurrent.futures
import time
from collections import deque
from dataclasses import dataclass, field

import numpy as np

from softprio.errors import ScenarioError, StartStateError
from softprio.perception.camera import CameraIntrinsics, CameraMount
from softprio.perception.markers import MarkerDetector, marker_image
from softprio.perception.render import CameraRenderer, Plate
from softprio.perception.tracker import MarkerBinding, MarkerTracker
from softprio.scene import Scene
from softprio.sim.sensor import line_fit
from softprio.sim.world import StaticMotion, World

#: Printed marker: the black square's pixels and the white quiet zone's on each side.
MARKER_PIXELS, MARKER_BORDER = 120, 24


@dataclass
class FrameResult:
    """What one frame gave: exposure time [s], the bound names seen with their world positions
    [m], the names that were in view but hidden, those out of view, the detection error against
    the truth [m] per seen name, and the frame's render and detection times [s]."""

    t: float
    seen: dict[str, np.ndarray]
    occluded: list[str]
    out_of_view: list[str]
    errors: dict[str, float]
    render_time: float
    detect_time: float


@dataclass
class CameraStats:
    """Counts over a run, per bound name where it says so."""

    frames: int = 0
    detections: dict[str, int] = field(default_factory=dict)
    occluded: dict[str, int] = field(default_factory=dict)
    out_of_view: dict[str, int] = field(default_factory=dict)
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
            "detections": dict(self.detections),
            "occluded_frames": dict(self.occluded),
            "out_of_view_frames": dict(self.out_of_view),
            "longest_blind_s": {k: round(v, 6) for k, v in self.longest_blind.items()},
            "detection_error_mm": {
                "median": stat(err, np.median),
                "p95": stat(err, lambda a: np.percentile(a, 95)),
                "max": stat(err, np.max),
            },
            "detection_time_ms": {"median": stat(ms, np.median), "max": stat(ms, np.max)},
            "render_time_ms": {"median": stat(np.asarray(self.render_times) * 1e3, np.median)},
        }


def plate_rotation(facing: np.ndarray) -> np.ndarray:
    """Rotation (world ← marker) of a marker whose face points along ``facing``, printed
    upright: its y as close to the world's +z as the facing allows."""
    z = np.asarray(facing, float) / np.linalg.norm(facing)
    up = np.array([0.0, 0.0, 1.0]) if abs(z[2]) < 0.95 else np.array([0.0, 1.0, 0.0])
    x = np.cross(up, z)
    x /= np.linalg.norm(x)
    return np.column_stack((x, np.cross(z, x), z))


class CameraSceneSensor:
    """Measures the bound obstacles and targets through rendered frames (see the module's note).

    Args:
        world: the true world (what is rendered; the truth errors are measured against).
        robot: the robot, drawn at the joint positions :meth:`observe` gives.
        intrinsics, mount: the camera; a mount on a robot frame moves with the arm.
        bindings: the markers and what they are fixed to; every moving obstacle and target needs
            one (a static one without is taken as known, as furniture is).
        facing: per bound name, the direction [world] its marker's face points; default: towards
            the camera at t = 0.
        rate: frames per second [Hz]; latency: exposure to measurement [s].
        estimator, window: ``last`` (last sighting, velocity by finite differences) or
            ``linear_fit`` over the last ``window`` sightings of each name.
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
        facing: dict[str, np.ndarray] | None = None,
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
        self.world, self.robot = world, robot
        self.intrinsics, self.mount = intrinsics, mount
        self.bindings = list(bindings)
        self.rate, self.latency = float(rate), float(latency)
        self.estimator, self.window = estimator, int(window)
        self.tracker = MarkerTracker(self.bindings, intrinsics)
        self.detector_name = dictionary_name
        plates = []
        for b in self.bindings:
            img = marker_image(b.marker_id, MARKER_PIXELS, MARKER_BORDER, dictionary_name)
            plates.append(Plate(b.name, img, b.size * img.shape[1] / MARKER_PIXELS))
        obstacles = {n: o.geometry for n, o in world.obstacles.items()}
        self._renderer_args = (intrinsics, plates, robot, obstacles)
        truth = world.scene(0.0)
        cam0 = self.camera_pose(None)
        self.plate_rotations = {}
        for b in self.bindings:
            p = self._truth(truth, b)
            face = (facing or {}).get(b.name)
            self.plate_rotations[b.name] = plate_rotation(cam0[1] - p if face is None else np.asarray(face, float))
        self._executor = concurrent.futures.ThreadPoolExecutor(1, thread_name_prefix="softprio-camera")
        self._local = None  # the worker's renderer and detector, made in its thread
        self._pending: deque[tuple[float, concurrent.futures.Future]] = deque()
        self._next_frame = 0
        self._tracks: dict[str, deque[tuple[float, np.ndarray]]] = {b.name: deque(maxlen=max(2, window))
                                                                      for b in self.bindings}  # fmt: skip
        self._last_seen: dict[str, float] = {}
        self.stats = CameraStats(detections={b.name: 0 for b in self.bindings},
                                 occluded={b.name: 0 for b in self.bindings},
                                 out_of_view={b.name: 0 for b in self.bindings},
                                 longest_blind={b.name: 0.0 for b in self.bindings})  # fmt: skip
        self._q = None
        #: The frame last made visible (for figures: its image is kept when keep_images is set).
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
        h = b.size / 2
        corners = p[:, None] + r @ np.array([[-h, h, 0], [h, h, 0], [h, -h, 0], [-h, -h, 0]]).T
        cam = r_wc.T @ (corners - p_wc[:, None])
        if np.any(cam[2] <= 0.05):
            return False
        px = self.intrinsics.project(cam.T)
        return bool(np.all((px[:, 0] >= 0) & (px[:, 0] <= self.intrinsics.width - 1)
                           & (px[:, 1] >= 0) & (px[:, 1] <= self.intrinsics.height - 1)))  # fmt: skip

    # ------------------------------------------------------------------ the worker
    def _process(self, t: float, q: np.ndarray | None, scene: Scene) -> FrameResult:
        if self._local is None:
            self._local = (CameraRenderer(*self._renderer_args), MarkerDetector(self.detector_name))
        renderer, detector = self._local
        camera = self.camera_pose(q)
        poses = self.marker_poses(scene)
        obstacles = {n: np.asarray(p) for n, (p, _) in scene.obstacles.items()}
        t0 = time.perf_counter()
        image = renderer.render(camera, poses, q, obstacles)
        t1 = time.perf_counter()
        sightings = self.tracker.sightings(detector.detect(image), camera)
        t2 = time.perf_counter()
        seen = {s.name: s.position for s in sightings}
        occluded, out_of_view, errors = [], [], {}
        for b in self.bindings:
            if b.name in seen:
                errors[b.name] = float(np.linalg.norm(seen[b.name] - self._truth(scene, b)))
            elif self._in_view(camera, poses[b.name], b):
                occluded.append(b.name)
            else:
                out_of_view.append(b.name)
        if self.keep_images:
            self.images.append((t, image))
        return FrameResult(t, seen, occluded, out_of_view, errors, t1 - t0, t2 - t1)

    def observe(self, t: float, q: np.ndarray) -> None:
        """Expose every frame due by time t [s] with the robot at joint positions q (the true
        ones: a frame sees the arm where it is), handing it to the worker."""
        while self._next_frame / self.rate <= t + 1e-12:
            tf = self._next_frame / self.rate
            self._next_frame += 1
            scene = self.world.scene(tf)
            self._pending.append((tf, self._executor.submit(self._process, tf, np.array(q, copy=True), scene)))

    def _take(self, result: FrameResult) -> None:
        st = self.stats
        st.frames += 1
        st.render_times.append(result.render_time)
        st.detect_times.append(result.detect_time)
        for name, p in result.seen.items():
            self._tracks[name].append((result.t, p))
            self._last_seen[name] = result.t
            st.detections[name] += 1
            st.errors.append(result.errors[name])
        for name in result.occluded:
            st.occluded[name] += 1
        for name in result.out_of_view:
            st.out_of_view[name] += 1

    def measure(self, t: float) -> Scene:
        """The scene the controller sees at time t [s] (t non-decreasing; call :meth:`observe`
        for t first). Raises :class:`~softprio.errors.StartStateError` if a bound marker is not
        seen in the first frame: nothing would say where its body is."""
        first = self.stats.frames == 0
        while self._pending and (first or self._pending[0][0] + self.latency <= t + 1e-12):
            _, fut = self._pending.popleft()
            self._take(fut.result())
            if first:
                missing = [b for b in self.bindings if b.name not in self._last_seen]
                if missing:
                    b = missing[0]
                    raise StartStateError(f"camera: marker {b.marker_id} ({b.kind} {b.name!r}) is not seen in the "
                                          "first frame; aim the camera at it or move it into view")  # fmt: skip
                first = False
        for name, seen in self._last_seen.items():
            st = self.stats.longest_blind
            st[name] = max(st[name], t - seen)
        out = self.world.scene(t)  # static, unbound ones as known; the bound ones replaced below
        for b in self.bindings:
            track = self._tracks[b.name]
            group = out.obstacles if b.kind == "obstacle" else out.targets
            group[b.name] = self._estimate(track, t)
        return out

    def _estimate(self, track, t: float) -> tuple[np.ndarray, np.ndarray]:
        if len(track) < 2:
            return track[-1][1].copy(), np.zeros(3)
        if self.estimator == "linear_fit":
            times = np.array([ts for ts, _ in track])
            ps = np.array([p for _, p in track])
            # Not beyond the last sighting: an unseen body's estimate is held, not extrapolated.
            return line_fit(times, ps, min(t, times[-1] + self.latency))
        (t0, p0), (t1, p1) = track[-2], track[-1]
        return p1.copy(), (p1 - p0) / (t1 - t0)

    def ages(self, t: float) -> dict[str, float]:
        """How old [s] each bound name's newest sighting is at time t."""
        return {name: max(0.0, t - seen) for name, seen in self._last_seen.items()}

    def age(self, t: float) -> float:
        """The oldest of :meth:`ages` (0 before any frame)."""
        return max(self.ages(t).values(), default=0.0)

    def close(self) -> None:
        """Stop the worker (after the frames it has)."""

        def free():
            if self._local is not None:
                self._local[0].close()
                self._local = None

        self._executor.submit(free).result()
        self._executor.shutdown(wait=True)

    def summary(self) -> dict:
        return self.stats.summary()
