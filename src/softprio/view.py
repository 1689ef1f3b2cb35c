"""3-D replay of a run as one self-contained HTML file (meshcat), with α(t) and clearance.

The scene (the robot's visual meshes from example-robot-data, obstacles with their safety
spheres, targets, the end-effector trail) and its animation — one keyframe per recorded
tick — are built with meshcat in this process (:class:`OfflineWindow`: no meshcat server, no
socket) and exported with ``static_html()``: meshes, the meshcat viewer and the data are all
inlined, so the file opens from disk with no server and no network. Every name in the page is
escaped (HTML text, and JSON inside its script element). A side panel adds play/pause, a
time slider and the α(t) / clearance figure with a cursor at the current time, driving
meshcat's own animator (``play``, ``pause``, ``seek``).
"""

from __future__ import annotations

import base64
import io
import zipfile
from html import escape as html_escape
from pathlib import Path

import numpy as np
import pinocchio as pin

from softprio.errors import SoftprioError
from softprio.fileio import atomic_write_text, strict_json
from softprio.objectives.base import CLEARANCE_KINDS
from softprio.runs.recorder import load_run

ROBOT_PATH = "softprio/robot"
COLOURS = {"obstacle": 0xD62728, "safety": 0xFF9896, "target": 0x2CA02C, "trail": 0x1F77B4}


class OfflineWindow:
    """A meshcat window that keeps the scene in this process and opens no socket.

    ``meshcat.Visualizer()`` starts a server subprocess whose web server listens on every
    network interface and serves the scene to anyone who can reach the port. A replay needs only
    the final scene, so this window applies each command to a scene tree itself (what meshcat's
    server does with them) and :meth:`get_scene` writes the self-contained page from it.
    """

    server_proc = None
    web_url = ""

    def __init__(self) -> None:
        from meshcat.servers.tree import SceneTree

        self.tree = SceneTree()

    def send(self, command) -> None:  # type: ignore[no-untyped-def]
        import umsgpack
        from meshcat.servers.tree import SceneTree, find_node

        data = command.lower()
        kind = data["type"]
        path = [p for p in data["path"].split("/") if p]
        packed = umsgpack.packb(data)
        node = find_node(self.tree, path) if kind != "delete" else None
        if kind == "set_object":
            node.object, node.properties = packed, []
        elif kind == "set_transform":
            node.transform = packed
        elif kind == "set_property":
            node.properties.append(packed)
        elif kind == "set_animation":
            node.animation = packed
        elif kind == "delete":
            if not path:
                self.tree = SceneTree()
            else:
                parent = find_node(self.tree, path[:-1])
                if path[-1] in parent:
                    del parent[path[-1]]
        else:
            raise SoftprioError(f"the offline replay window does not support meshcat command {kind!r}")

    def get_scene(self) -> str:
        """The page: meshcat's viewer script inlined, then every recorded command."""
        from meshcat.servers.tree import walk
        from meshcat.servers.zmqserver import VIEWER_ROOT, create_command

        commands = []
        for node in walk(self.tree):
            blobs = [node.object, *node.properties, node.transform, node.animation]
            commands += [create_command(b) for b in blobs if b is not None]
        viewer_js = (Path(VIEWER_ROOT) / "main.min.js").read_text()
        return (
            "<!DOCTYPE html>\n<html><head><meta charset=utf-8><title>softprio replay</title></head><body>\n"
            '<div id="meshcat-pane"></div>\n<script>\n' + viewer_js + "\n</script>\n<script>\n"
            'var viewer = new MeshCat.Viewer(document.getElementById("meshcat-pane"));\n'
            + "".join(commands)
            + "\n</script>\n<style>body {margin: 0;} #meshcat-pane {width: 100vw; height: 100vh; overflow: hidden;}"
            "</style>\n</body></html>\n"
        )


def _visualizer():
    """A meshcat Visualizer on an :class:`OfflineWindow` (no server, no socket)."""
    import meshcat

    return meshcat.Visualizer(window=OfflineWindow())


def _figure(arrays: dict[str, np.ndarray], meta: dict) -> tuple[str, dict[str, float]]:
    """α(t) above, clearance below, as a PNG data URL, and the x-axis span in figure fractions."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t = arrays["t"]
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(5.2, 5.0), sharex=True)
    for i, name in enumerate(meta["tasks"]):
        top.plot(t, arrays["alpha"][:, i], lw=1.1, label=name)
    top.set(ylabel="task priority α", ylim=(-0.05, 1.05))
    top.legend(fontsize=7, loc="upper right")
    for j, c in enumerate(meta["constraints"]):
        if c["type"] in CLEARANCE_KINDS:
            bottom.plot(t, -c["bound"] + arrays["margin_true"][:, j], lw=1.1, label=c["name"])
            bottom.axhline(-c["bound"], color="k", ls="--", lw=0.8)
    bottom.set(xlabel="time [s]", ylabel="clearance [m]")
    if meta["constraints"]:
        bottom.legend(fontsize=7, loc="upper right")
    for ax in (top, bottom):
        ax.grid(alpha=0.3)
        ax.set_xlim(t[0], t[-1] if t[-1] > t[0] else t[0] + 1)
    fig.tight_layout()
    pos = bottom.get_position()
    top_pos = top.get_position()
    span = {"x0": pos.x0, "x1": pos.x1, "y0": 1 - top_pos.y1, "y1": 1 - pos.y0, "t0": float(t[0]),
            "t1": float(t[-1] if t[-1] > t[0] else t[0] + 1)}  # fmt: skip
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=100)
    plt.close(fig)
    return "data:image/png;base64," + base64.b64encode(buf.getvalue()).decode(), span


def build_replay(run_dir: Path) -> str:
    """The replay HTML of a run folder written by ``softprio run`` (run.npz + scenario.yaml)."""
    import meshcat.geometry as g
    from meshcat.animation import Animation

    from softprio.scenario import load_scenario
    from softprio.scenario.build import build_robot

    run_dir = Path(run_dir)
    for needed in ("run.npz", "scenario.yaml"):
        if not (run_dir / needed).is_file():
            raise SoftprioError(f"{run_dir} is not a run folder: {needed} is missing")
    try:
        arrays, meta = load_run(run_dir / "run.npz")
        for key in ("t", "q", "alpha", "margin_true"):
            arrays[key]
    except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile) as exc:
        raise SoftprioError(f"{run_dir / 'run.npz'} is not a readable run file ({type(exc).__name__})") from None
    robot = build_robot(load_scenario(str(run_dir / "scenario.yaml")).robot)
    if robot.visual_model is None:
        raise SoftprioError(f"robot {robot.name!r} has no visual model to draw")
    model, vmodel = robot.model, robot.visual_model
    data, vdata = model.createData(), pin.GeometryData(vmodel)
    vis = _visualizer()
    vis.delete()
    root = vis[ROBOT_PATH]
    for geom in vmodel.geometryObjects:
        _add_geometry(root[geom.name], geom, g)
    safety = {c["obstacle"]: -c["bound"] for c in meta["constraints"] if c["type"] in CLEARANCE_KINDS and c["obstacle"]}
    for k, (name, info) in enumerate(meta["obstacles"].items()):
        body = vis[f"softprio/obstacles/{name}/body"]
        for part, (shape, local) in enumerate(_obstacle_parts(info, g)):
            body[str(part)].set_object(shape, g.MeshLambertMaterial(color=COLOURS["obstacle"]))
            body[str(part)].set_transform(local)
        if name in safety and info.get("shape", "sphere") == "sphere":
            vis[f"softprio/obstacles/{name}/safety"].set_object(
                g.Sphere(safety[name]), g.MeshLambertMaterial(color=COLOURS["safety"], opacity=0.25, transparent=True)
            )
        del k
    for name in meta["targets"]:
        vis[f"softprio/targets/{name}"].set_object(g.Sphere(0.015), g.MeshLambertMaterial(color=COLOURS["target"]))
    ee = meta["constraints"][0]["frame"] if meta["constraints"] else None
    ee_id = model.getFrameId(ee) if ee and model.existFrame(ee) else None
    trail = []
    dt = float(meta["dt"])
    anim = Animation(default_framerate=round(1.0 / dt))
    for i, q in enumerate(arrays["q"]):
        pin.forwardKinematics(model, data, q)
        pin.updateGeometryPlacements(model, data, vmodel, vdata)
        if ee_id is not None:
            pin.updateFramePlacement(model, data, ee_id)
            trail.append(data.oMf[ee_id].translation.copy())
        with anim.at_frame(vis, i) as frame:
            for geom, placement in zip(vmodel.geometryObjects, vdata.oMg, strict=True):
                frame[f"{ROBOT_PATH}/{geom.name}"].set_transform(placement.homogeneous)
            for k, name in enumerate(meta["obstacles"]):
                frame[f"softprio/obstacles/{name}"].set_transform(_translation(arrays["obstacles"][i, k]))
            for k, name in enumerate(meta["targets"]):
                frame[f"softprio/targets/{name}"].set_transform(_translation(arrays["targets"][i, k]))
    if trail:
        pts = np.array(trail).T.astype(np.float32)
        vis["softprio/trail"].set_object(
            g.Line(g.PointsGeometry(pts), g.LineBasicMaterial(color=COLOURS["trail"], linewidth=2))
        )
    # The first frame as the still pose, and a camera framing the arm.
    pin.forwardKinematics(model, data, arrays["q"][0])
    pin.updateGeometryPlacements(model, data, vmodel, vdata)
    for geom, placement in zip(vmodel.geometryObjects, vdata.oMg, strict=True):
        root[geom.name].set_transform(placement.homogeneous)
    # The obstacles and targets too: before the slider first moves, the still scene is this one.
    for k, name in enumerate(meta["obstacles"]):
        vis[f"softprio/obstacles/{name}"].set_transform(_translation(arrays["obstacles"][0, k]))
    for k, name in enumerate(meta["targets"]):
        vis[f"softprio/targets/{name}"].set_transform(_translation(arrays["targets"][0, k]))
    vis["/Cameras/default/rotated/<object>"].set_property("position", [1.3, 0.9, 1.3])
    vis.set_animation(anim, play=False)
    html = vis.static_html()
    figure, span = _figure(arrays, meta)
    run = {
        "scenario": meta["scenario"], "method": meta["method"], "times": arrays["t"].tolist(),
        "q": np.round(arrays["q"], 6).tolist(), "joints": meta["joints"], "span": span,
    }  # fmt: skip
    title = html_escape(f"{meta['scenario']} — {meta['method']}")
    panel = _PANEL.replace("__FIGURE__", figure).replace("__TITLE__", title)
    # JSON inside <script>: "<" as its escape, so no name can close the element or open a comment.
    panel = panel.replace("__RUN__", strict_json(run, indent=None).replace("<", "\\u003c"))
    return html.replace("</body>", panel + "\n</body>")


def _translation(p: np.ndarray) -> np.ndarray:
    T = np.eye(4)
    T[:3, 3] = p
    return T


def _add_geometry(node, geom, g) -> None:
    """One visual geometry of the robot as a meshcat object (meshes in their own format)."""
    colour = geom.meshColor
    rgb = int(colour[0] * 255) << 16 | int(colour[1] * 255) << 8 | int(colour[2] * 255)
    material = g.MeshLambertMaterial(color=rgb if colour[:3].any() else 0x999999)
    primitive = _primitive(geom, g)
    if primitive is not None:
        shape, transform = primitive
        node["mesh"].set_object(shape, material)
        node["mesh"].set_transform(transform)
        return
    path = Path(geom.meshPath)
    if path.suffix.lower() == ".dae":
        mesh = g.DaeMeshGeometry.from_file(str(path))
    elif path.suffix.lower() == ".stl":
        mesh = g.StlMeshGeometry.from_file(str(path))
    elif path.suffix.lower() == ".obj":
        mesh = g.ObjMeshGeometry.from_file(str(path))
    else:
        raise SoftprioError(f"visual geometry {geom.name!r}: mesh format {path.suffix!r} is not supported")
    # The mesh sits in a child node carrying its scale; the animation moves the parent.
    node["mesh"].set_object(mesh, material)
    scale = np.eye(4)
    scale[:3, :3] = np.diag(geom.meshScale)
    node["mesh"].set_transform(scale)


def _obstacle_parts(info: dict, g) -> list[tuple[object, np.ndarray]]:
    """(meshcat shape, transform in the obstacle's frame) of each part drawing an obstacle:
    its fixed rotation, and meshcat's y-axis cylinders turned onto the shape's z axis; a
    capsule is a cylinder and two spheres, a plane a 2 m × 2 m slab just below its surface."""
    kind = info.get("shape", "sphere")
    rot = np.eye(4)
    rot[:3, :3] = np.asarray(info.get("rotation", np.eye(3)), dtype=float)
    turn = np.eye(4)
    turn[1:3, 1:3] = [[0.0, -1.0], [1.0, 0.0]]

    def shifted(z: float) -> np.ndarray:
        t = np.eye(4)
        t[2, 3] = z
        return rot @ t

    r, length = float(info["radius"]), float(info.get("length") or 0.0)
    if kind == "box":
        return [(g.Box(list(info["size"])), rot)]
    if kind == "cylinder":
        return [(g.Cylinder(length, r), rot @ turn)]
    if kind == "capsule":
        return [
            (g.Cylinder(length, r), rot @ turn),
            (g.Sphere(r), shifted(length / 2)),
            (g.Sphere(r), shifted(-length / 2)),
        ]
    if kind == "plane":
        return [(g.Box([2.0, 2.0, 0.002]), shifted(-0.001))]
    return [(g.Sphere(max(r, 0.01)), rot)]


def _primitive(geom, g):
    """(meshcat shape, local transform) for a box, sphere or cylinder geometry, else None.
    Cylinders: coal's axis is z, meshcat's is y, hence the quarter turn about x."""
    shape, kind = geom.geometry, type(geom.geometry).__name__
    if kind == "Box":
        return g.Box((2.0 * np.asarray(shape.halfSide)).tolist()), np.eye(4)
    if kind == "Sphere":
        return g.Sphere(float(shape.radius)), np.eye(4)
    if kind == "Cylinder":
        turn = np.eye(4)
        turn[1:3, 1:3] = [[0.0, -1.0], [1.0, 0.0]]
        return g.Cylinder(2.0 * float(shape.halfLength), float(shape.radius)), turn
    return None


def write_replay(run_dir: Path, out: Path | None = None) -> Path:
    """Write the replay of ``run_dir`` (default ``run_dir/view.html``) atomically."""
    out = out or Path(run_dir) / "view.html"
    if out.is_dir():
        raise SoftprioError(f"--out {out}: is a folder; give the replay's file name, e.g. {out / 'view.html'}")
    atomic_write_text(out, build_replay(Path(run_dir)))
    return out


_PANEL = """
<div id="softprio-panel" style="position:fixed;top:0;right:0;width:540px;height:100vh;background:#fff;
 border-left:1px solid #ccc;font:13px sans-serif;padding:8px;box-sizing:border-box;overflow:auto;z-index:10">
  <div style="font-weight:bold;margin-bottom:6px">__TITLE__</div>
  <button id="softprio-play">play</button> <button id="softprio-pause">pause</button>
  <input id="softprio-slider" type="range" min="0" max="1" step="0.001" value="0" style="width:300px">
  <span id="softprio-time">0.00 s</span>
  <div style="position:relative;margin-top:6px">
    <img id="softprio-figure" src="__FIGURE__" style="width:520px;display:block">
    <div id="softprio-cursor" style="position:absolute;top:0;width:2px;background:#d62728;pointer-events:none"></div>
  </div>
</div>
<script id="softprio-run" type="application/json">__RUN__</script>
<script>
(function () {
  var run = JSON.parse(document.getElementById("softprio-run").textContent);
  var slider = document.getElementById("softprio-slider"), label = document.getElementById("softprio-time");
  var img = document.getElementById("softprio-figure"), cursor = document.getElementById("softprio-cursor");
  var pane = document.getElementById("meshcat-pane");
  pane.style.width = "calc(100vw - 540px)";
  window.softprioRun = run;
  function animator() { return (typeof viewer !== "undefined" && viewer.animator) ? viewer.animator : null; }
  function place(t) {
    var s = run.span, w = img.clientWidth, h = img.clientHeight;
    var x = (s.x0 + (s.x1 - s.x0) * (t - s.t0) / (s.t1 - s.t0)) * w;
    cursor.style.left = x + "px"; cursor.style.top = (s.y0 * h) + "px";
    cursor.style.height = ((s.y1 - s.y0) * h) + "px";
    label.textContent = t.toFixed(2) + " s";
  }
  slider.max = run.times[run.times.length - 1];
  slider.addEventListener("input", function () {
    var a = animator(); var t = parseFloat(slider.value);
    // meshcat's actions only apply once started: start them, stop the clock, then seek.
    if (a) { if (!a.playing) { a.play(); a.pause(); } a.seek(t); a.display_progress(t); }
    place(t);
  });
  document.getElementById("softprio-play").onclick = function () { var a = animator(); if (a) a.play(); };
  document.getElementById("softprio-pause").onclick = function () { var a = animator(); if (a) a.pause(); };
  window.softprioSeek = function (t) { slider.value = t; slider.dispatchEvent(new Event("input")); };
  function tick() {
    var a = animator();
    if (a && a.playing) { slider.value = a.time; place(a.time); }
    window.requestAnimationFrame(tick);
  }
  img.onload = function () { place(0); };
  window.addEventListener("resize", function () { if (viewer && viewer.set_3d_pane_size) viewer.set_3d_pane_size(); });
  tick();
})();
</script>
"""
