"""A live 3-D view of a run while it goes (``softprio run ... --live``): the robot, the obstacles,
the targets and a bar per task weight α, in the browser, from viser.

The viewer is a process of its own (``python -m softprio.live``): the control loop hands it a
frame (time, joint positions, weights, the measured obstacle and target positions) at most
``rate`` times a second through a socket with room for a few frames, never waiting: when the
viewer falls behind, frames are dropped (counted), not ticks. The viewer computes the placements
itself (Pinocchio, from the scenario's robot), so the control process does no drawing work.
"""

from __future__ import annotations

import json
import select
import socket
import subprocess
import sys
import time

import numpy as np

from softprio.errors import SoftprioError
from softprio.scene import Scene


class LiveView:
    """The control side of a live view (see the module's docstring).

    Args:
        robot_spec: the scenario's ``robot`` block as JSON (the viewer builds the same model).
        weights: the weight names, in α's order.
        obstacles: name → (shape, radius [m], box size or None) of the world's obstacles.
        targets: the world's target names.
        port: the viewer's HTTP port on 127.0.0.1 (viser takes the next free one if it is in use;
            :attr:`url` says which).
        rate: most frames per second handed to the viewer [Hz].
    """

    def __init__(self, robot_spec: str, weights: list[str], obstacles: dict[str, tuple], targets: list[str],
                 port: int = 8080, rate: float = 30.0, timeout: float = 60.0) -> None:  # fmt: skip
        import importlib.util

        if importlib.util.find_spec("viser") is None:
            raise SoftprioError("the live view needs viser: pip install 'softprio[viewer]'")
        ours, theirs = socket.socketpair(socket.AF_UNIX, socket.SOCK_SEQPACKET)
        # A few frames of room: a viewer that falls behind loses frames here, the loop never waits.
        ours.setsockopt(socket.SOL_SOCKET, socket.SO_SNDBUF, 16384)
        self._proc = subprocess.Popen([sys.executable, "-m", "softprio.live", str(theirs.fileno())],
                                      pass_fds=(theirs.fileno(),), stdin=subprocess.DEVNULL,
                                      stdout=subprocess.DEVNULL)  # fmt: skip
        theirs.close()
        self._sock = ours
        config = {"robot": robot_spec, "weights": weights, "obstacles": obstacles, "targets": targets, "port": port}
        ours.send(json.dumps(config).encode())
        ready, _, _ = select.select([ours], [], [], timeout)
        answer = ours.recv(4096) if ready else b""
        if not answer:
            self._proc.kill()
            raise SoftprioError(f"the live view did not start near port {port} (its error, if any, is above)")
        self.url = f"http://127.0.0.1:{json.loads(answer)['port']}"
        ours.setblocking(False)
        self.period = 1.0 / rate
        self._next = 0.0
        self.sent = self.dropped = 0
        self._obstacles, self._targets = list(obstacles), list(targets)

    def offer(self, t: float, q: np.ndarray, alpha: np.ndarray, scene: Scene) -> None:
        """Hand the viewer this tick's frame if one is due; never blocks."""
        now = time.monotonic()
        if now < self._next:
            return
        self._next = now + self.period
        parts = [np.array([t, len(q), len(alpha)], dtype=float), np.asarray(q, dtype=float), alpha]
        parts += [np.asarray(scene.obstacles[n][0], dtype=float) if n in scene.obstacles else np.full(3, np.nan)
                  for n in self._obstacles]  # fmt: skip
        parts += [np.asarray(scene.targets[n][0], dtype=float) if n in scene.targets else np.full(3, np.nan)
                  for n in self._targets]  # fmt: skip
        try:
            self._sock.send(np.concatenate(parts).tobytes())
            self.sent += 1
        except (BlockingIOError, BrokenPipeError, ConnectionResetError):
            self.dropped += 1

    def summary(self) -> dict:
        """Frames handed to the viewer, frames dropped (it was busy, or gone), whether it still runs."""
        return {"url": self.url, "frames_sent": self.sent, "frames_dropped": self.dropped,
                "viewer_alive": self._proc.poll() is None}  # fmt: skip

    def close(self) -> None:
        """Stop the viewer (its page then says it lost the connection)."""
        self._sock.close()
        try:
            self._proc.wait(5.0)
        except subprocess.TimeoutExpired:
            self._proc.kill()
            self._proc.wait()


def for_episode(ep, port: int) -> LiveView:
    """A live view of an episode's robot, weights, obstacles and targets."""
    obstacles = {name: (o.geometry.type, float(o.radius), None if o.geometry.size is None else list(o.geometry.size))
                 for name, o in ep.world.obstacles.items()}  # fmt: skip
    return LiveView(ep.scenario.robot.model_dump_json(), ep.controller.weight_names, obstacles,
                    list(ep.world.targets), port)  # fmt: skip


def _serve(fd: int) -> int:
    """The viewer process: the configuration, then frames, from the control process's socket."""
    import pinocchio as pin
    import trimesh
    import viser

    from softprio.scenario.build import build_robot
    from softprio.scenario.schema import RobotSpec

    sock = socket.socket(fileno=fd)
    config = json.loads(sock.recv(1 << 20))
    weights, obstacles, targets = config["weights"], config["obstacles"], config["targets"]
    robot = build_robot(RobotSpec.model_validate_json(config["robot"]))
    model, vmodel = robot.model, robot.visual_model
    data = model.createData()
    server = viser.ViserServer(host="127.0.0.1", port=config["port"], verbose=False)
    server.initial_camera.position = (1.4, 1.0, 1.2)  # an arm's workspace from the front right
    server.initial_camera.look_at = (0.2, 0.0, 0.3)
    parts = []
    if vmodel is not None:
        vdata = pin.GeometryData(vmodel)
        for k, geom in enumerate(vmodel.geometryObjects):
            try:
                mesh = trimesh.load(geom.meshPath, force="mesh")
            except (ValueError, OSError, ImportError):  # a primitive shape, an unreadable file: not drawn
                continue
            mesh.apply_scale(geom.meshScale)
            parts.append((k, server.scene.add_mesh_trimesh(f"/robot/{k}", mesh)))
    moving = {}
    for name, (shape, radius, size) in obstacles.items():
        if shape == "box" and size is not None:
            moving[name] = server.scene.add_box(f"/obstacles/{name}", dimensions=tuple(size), color=(214, 39, 40))
        else:
            moving[name] = server.scene.add_icosphere(f"/obstacles/{name}", radius=max(radius, 0.01),
                                                      color=(214, 39, 40))  # fmt: skip
    goals = {name: server.scene.add_icosphere(f"/targets/{name}", radius=0.015, color=(44, 160, 44))
             for name in targets}  # fmt: skip
    clock = server.gui.add_text("time [s]", initial_value="0.00", disabled=True)
    with server.gui.add_folder("task priorities α"):
        bars = [server.gui.add_slider(name, min=0.0, max=1.0, step=0.01, initial_value=1.0, disabled=True)
                for name in weights]  # fmt: skip
    sock.send(json.dumps({"port": server.get_port()}).encode())
    while True:
        frame = sock.recv(1 << 16)
        if not frame:  # the control process closed its end: the run is over
            break
        x = np.frombuffer(frame, dtype=float)
        t, nq, nw = x[0], int(x[1]), int(x[2])
        q, alpha, rest = x[3 : 3 + nq], x[3 + nq : 3 + nq + nw], x[3 + nq + nw :].reshape(-1, 3)
        pin.forwardKinematics(model, data, q)
        with server.atomic():
            if parts:
                pin.updateGeometryPlacements(model, data, vmodel, vdata)
                for k, handle in parts:
                    placement = vdata.oMg[k]
                    quat = pin.Quaternion(placement.rotation)
                    handle.position = tuple(placement.translation)
                    handle.wxyz = (quat.w, quat.x, quat.y, quat.z)
            for name, p in zip([*obstacles, *targets], rest, strict=False):
                if np.isfinite(p).all():
                    (moving.get(name) or goals[name]).position = tuple(p)
            clock.value = f"{t:.2f}"
            for bar, a in zip(bars, alpha, strict=False):
                bar.value = float(np.clip(a, 0.0, 1.0))
    server.stop()
    return 0


if __name__ == "__main__":
    sys.exit(_serve(int(sys.argv[1])))
