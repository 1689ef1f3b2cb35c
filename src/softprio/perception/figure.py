"""One run's camera, drawn: the frame at a chosen time with the detected markers outlined (and
where each bound marker truly is), beside the true clearance over the run with the ticks the
AGV went unseen, the clearance grew and the arm held shaded."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from softprio.errors import SoftprioError


def frame_with_detections(ep, q: np.ndarray, t: float) -> tuple[np.ndarray, list]:
    """The camera's frame at time t [s] with the robot at joint positions q (RGB, H×W×3), the
    detected markers outlined with their ids; also the detections."""
    from softprio.perception.camera_sensor import CameraSceneSensor
    from softprio.perception.markers import MarkerDetector, cv2_module
    from softprio.perception.render import CameraRenderer

    sensor = ep.sensor
    if not isinstance(sensor, CameraSceneSensor):
        raise SoftprioError(f"scenario {ep.scenario.name!r} has no camera (sensor.camera)")
    cv2 = cv2_module()
    renderer = CameraRenderer(*sensor._renderer_args)
    try:
        scene = ep.world.scene(t)
        image = renderer.render(sensor.camera_pose(q), sensor.marker_poses(scene), q,
                                {n: np.asarray(p) for n, (p, _) in scene.obstacles.items()})  # fmt: skip
    finally:
        renderer.close()
    found = MarkerDetector(sensor.detector_name).detect(image)
    out = np.ascontiguousarray(image.copy())
    if found:
        corners = [d.corners.reshape(1, 4, 2).astype(np.float32) for d in found]
        ids = np.array([[d.marker_id] for d in found], dtype=np.int32)
        cv2.aruco.drawDetectedMarkers(out, corners, ids, (0, 200, 0))
    return out, found


def camera_figure(result, ep, at: float, out: str | Path) -> Path:
    """Write the figure for a finished run (``result`` from :func:`~softprio.runs.run_episode`
    on episode ``ep``'s scenario) with the frame at time ``at`` [s]."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    a = result.arrays
    t = a["t"]
    k = int(np.clip(np.searchsorted(t, at), 0, len(t) - 1))
    image, found = frame_with_detections(ep, a["q"][k], float(t[k]))
    fig, (ax_img, ax_m) = plt.subplots(1, 2, figsize=(12, 4.2), gridspec_kw={"width_ratios": [1.1, 1.4]})
    ax_img.imshow(image)
    ax_img.set_axis_off()
    seen = ", ".join(str(d.marker_id) for d in found) or "none"
    ax_img.set_title(f"camera at t = {t[k]:.2f} s (markers found: {seen})", fontsize=10)
    margins = a["margin_true"] * 1e3
    names = list(result.summary.get("constraints", {}))
    for j in range(margins.shape[1]):
        ax_m.plot(t, margins[:, j], lw=1.2, label=names[j] if j < len(names) else f"constraint {j}")
    ax_m.axhline(0.0, color="k", lw=0.8)
    blind = a["camera_age"] > ep.scenario.sensor.camera.blind.hold_age
    held = a["camera_hold"] > 0
    top = max(float(np.nanmax(margins)), 1.0)
    shade = {"step": "mid", "label": None}
    ax_m.fill_between(t, 0, top, where=blind, color="tab:orange", alpha=0.2, **{**shade, "label": "unseen: grown"})
    ax_m.fill_between(t, 0, top, where=held, color="tab:red", alpha=0.25, **{**shade, "label": "unseen: arm holds"})
    ax_m.axvline(t[k], color="tab:gray", ls="--", lw=0.8)
    ax_m.set_xlabel("time [s]")
    ax_m.set_ylabel("true margin to the safety distance [mm]")
    ax_m.set_title(f"{ep.scenario.name}: clearance against the true obstacle", fontsize=10)
    ax_m.legend(fontsize=8, loc="upper right")
    fig.tight_layout()
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out
