"""Suite ``camera``: how well rendered markers are found (position error against the truth, by
distance), and what a camera running beside the control loop does to the compiled tick."""

from __future__ import annotations

import threading
import time

import numpy as np

from softprio.bench.common import Table, stats_us
from softprio.bench.tick import recorded_states
from softprio.fast import compile_controller
from softprio.perception.sources import Frame, FrameSource

#: The built-in camera scenes' marker [m] and image.
MARKER_SIZE, WIDTH, HEIGHT, FOVY = 0.16, 640, 480, 58.0
#: A real camera's rate [Hz], and the loop the tick is timed in: one tick per period.
CAMERA_RATE, LOOP_PERIOD = 30.0, 0.001


def accuracy(quick: bool) -> Table:
    """Random poses of a 0.16 m marker (tilted by a 0.3 rad normal rotation) in 640×480 frames."""
    from scipy.spatial.transform import Rotation

    from softprio.perception.camera import CameraIntrinsics, look_at
    from softprio.perception.camera_sensor import MARKER_BORDER, MARKER_PIXELS
    from softprio.perception.markers import MarkerDetector, marker_image, marker_pose, reprojection_error
    from softprio.perception.render import CameraRenderer, Plate
    from softprio.perception.tracker import upright_rotation

    k = CameraIntrinsics.from_fovy(WIDTH, HEIGHT, FOVY)
    img = marker_image(3, MARKER_PIXELS, MARKER_BORDER)
    renderer = CameraRenderer(k, [Plate("m", img, MARKER_SIZE * img.shape[1] / MARKER_PIXELS)])
    detector = MarkerDetector()
    cam_r = look_at(np.zeros(3), np.array([1.0, 0.0, 0.0]))
    rng = np.random.default_rng(0)
    table = Table(
        "Marker position from rendered frames against the truth (0.16 m marker, 640×480, 58° vertical field)",
        ["distance m", "frames", "found %", "median mm", "p95 mm", "max mm", "reprojection median px"],
    )
    n = 10 if quick else 60
    every: list[float] = []
    for lo, hi in ((0.5, 0.75), (0.75, 1.0), (1.0, 1.25), (1.25, 1.5)):
        errors, reproj, found = [], [], 0
        for _ in range(n):
            direction = np.array([1.0, rng.uniform(-0.25, 0.25), rng.uniform(-0.18, 0.18)])
            p = rng.uniform(lo, hi) * direction / np.linalg.norm(direction)
            rot = upright_rotation(-p) @ Rotation.from_rotvec(rng.normal(0.0, 0.3, 3)).as_matrix()
            hits = detector.detect(renderer.render((cam_r, np.zeros(3)), {"m": (rot, p)}))
            if len(hits) != 1:
                continue
            found += 1
            pose = marker_pose(hits[0].corners, MARKER_SIZE, k)
            errors.append(np.linalg.norm(cam_r @ pose[1] - p) * 1e3)
            reproj.append(reprojection_error(hits[0].corners, MARKER_SIZE, k, pose))
        e = np.asarray(errors)
        every += errors
        table.add(f"{lo:.2f}-{hi:.2f}", n, 100.0 * found / n, float(np.median(e)), float(np.percentile(e, 95)),
                  float(e.max()), float(np.median(reproj)))  # fmt: skip
    e = np.asarray(every)
    table.add("0.50-1.50", 4 * n, 100.0 * e.size / (4 * n), float(np.median(e)), float(np.percentile(e, 95)),
              float(e.max()), "")  # fmt: skip
    renderer.close()
    table.notes.append("Issue #32's bound: ≤ 5 mm median and ≤ 15 mm p95 at 0.5-1.5 m (also a test).")
    return table


class StoredFrames(FrameSource):
    """Stored frames handed out again and again at the camera's rate, stamped on the monotonic
    clock: a live camera without a camera."""

    clock = "monotonic"

    def __init__(self, frames: list[np.ndarray]) -> None:
        super().__init__()
        self.name = "stored frames"
        self.stored, self.k, self.next = frames, 0, time.monotonic()

    def _read(self) -> Frame:
        delay = self.next - time.monotonic()
        if delay > 0:
            time.sleep(delay)
        self.next += 1.0 / CAMERA_RATE
        self.k += 1
        return Frame(self.stored[self.k % len(self.stored)], time.monotonic(), self.k)


def _tick_block(ctrl, states, n: int) -> np.ndarray:
    """n ticks, one per loop period (the rest of the period asleep, as a fixed-rate loop is)."""
    out = np.empty(n)
    clock = time.perf_counter
    for i in range(n):
        t0 = clock()
        ctrl.tick(*states[i % len(states)])
        out[i] = clock() - t0
        rest = LOOP_PERIOD - (clock() - t0)
        if rest > 0:
            time.sleep(rest)
    return out


def tick_beside_camera(quick: bool) -> Table:
    """The compiled tick of ``paper-dynamic-obstacle-camera``'s controller alone, beside a camera
    that detects markers at 30 Hz in its own thread (a live camera's work), and beside a camera
    that renders its frames too (the simulated camera on franky-sim or a plant)."""
    from softprio.perception.markers import MarkerDetector
    from softprio.perception.sources import FrameThread
    from softprio.scenario import build_episode, load_scenario

    duration = "2.0" if quick else "6.0"
    states, ep = recorded_states("paper-dynamic-obstacle-improved", [f"control.duration={duration}"])
    ctrl = compile_controller(ep.controller, states[0][2])
    camera_ep = build_episode(load_scenario("paper-dynamic-obstacle-camera", [f"control.duration={duration}"]))
    sensor = camera_ep.sensor
    sensor.keep_images = True
    for j in range(10):  # frames of the scene as the camera sees it, for the detection-only camera
        sensor.observe(j / CAMERA_RATE, states[min(j * 3, len(states) - 1)][0])
    sensor.measure(10 / CAMERA_RATE + 1.0)
    frames = [img for _, img in sensor.images]
    sensor.close()
    detector = MarkerDetector()

    def detect(frame: Frame) -> None:
        sensor.tracker.sightings(detector.detect(frame.image), (np.eye(3), np.zeros(3)))

    def detecting():
        thread = FrameThread(StoredFrames(frames), detect)
        thread.start()
        return thread.stop

    def rendering():
        from softprio.perception.render import CameraRenderer

        stop = threading.Event()

        def work() -> None:
            r = CameraRenderer(*sensor._renderer_args)
            scene = camera_ep.world.scene(0.0)
            cam, poses = sensor.camera_pose(None), sensor.marker_poses(scene)
            k = 0
            while not stop.is_set():
                image = r.render(cam, poses, states[k % len(states)][0])
                MarkerDetector().detect(image)
                k += 1
            r.close()

        thread = threading.Thread(target=work, daemon=True)
        thread.start()
        return lambda: (stop.set(), thread.join())

    conditions = {"no camera": None, "camera: detection thread, 30 Hz": detecting,
                  "camera: rendering and detection thread": rendering}  # fmt: skip
    times: dict[str, list[np.ndarray]] = {name: [] for name in conditions}
    n = 300 if quick else 1500
    for _ in range(5):  # blocks interleaved, so that a drift of the machine reaches every condition
        for name, start in conditions.items():
            stop = start() if start is not None else None
            time.sleep(0.3)
            times[name].append(_tick_block(ctrl, states, n))
            if stop is not None:
                stop()
    table = Table(
        "Compiled tick of paper-dynamic-obstacle-camera's controller beside a camera thread "
        f"(one tick per {LOOP_PERIOD * 1e3:g} ms period)",
        ["condition", "median µs", "p95 µs", "p99 µs", "max µs", "ticks", "median / alone"],
    )
    alone = float(np.median(np.concatenate(times["no camera"])))
    for name, blocks in times.items():
        x = np.concatenate(blocks)
        st = stats_us(x)
        table.add(name, st["median_us"], st["p95_us"], st["p99_us"], float(x.max() * 1e6), st["n"],
                  st["median_us"] / (alone * 1e6))  # fmt: skip
    table.notes.append(
        "The detection thread is a live camera's work (OpenCV releases the interpreter while it detects); "
        "the rendering thread adds MuJoCo's CPU rendering (Mesa llvmpipe, which spreads over the cores), the "
        "simulated camera's cost, not a real camera's."
    )
    return table


def run(quick: bool) -> list[Table]:
    return [accuracy(quick), tick_beside_camera(quick)]
