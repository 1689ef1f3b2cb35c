"""Suite ``robot``: the real-time loop against franky-sim (a MuJoCo FR3 behind the libfranka
protocol, a process of its own) at 500 Hz and 1 kHz, with the robot's driver in a host process
and inside the control process; and ``fr3-static`` on softprio's own plants and on franky-sim
side by side."""

from __future__ import annotations

import contextlib
import select
import signal
import subprocess
import sys
from collections.abc import Iterator

from softprio.bench.common import Table
from softprio.errors import SoftprioError
from softprio.runs import run_episode
from softprio.scenario import load_scenario

SCENE = "fr3-static"


@contextlib.contextmanager
def franky_sim(host: str) -> Iterator[None]:
    """A fresh franky-sim at ``host`` (softprio.connection.frankysim) for the block's duration."""
    proc = subprocess.Popen([sys.executable, "-m", "softprio.connection.frankysim", "--host", host],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)  # fmt: skip
    try:
        ready, _, _ = select.select([proc.stdout], [], [], 60.0)
        line = proc.stdout.readline() if ready else ""
        if "serving" not in line:
            raise SoftprioError(f"franky-sim did not start at {host}: {line.strip()!r}")
        yield
    finally:
        proc.send_signal(signal.SIGINT)
        try:
            proc.wait(10)
        except subprocess.TimeoutExpired:
            proc.kill()


def _on_franky_sim(host: str, overrides: list[str]) -> dict:
    from softprio.realtime.session import run_connected

    sc = load_scenario(SCENE, ["connection.type=franka", f"connection.host={host}", *overrides])
    with franky_sim(host):
        return run_connected(sc).summary


def _outcome(summary: dict) -> tuple[float, float, float | None, object]:
    err = summary["objectives"]["distance_fr3_hand_tcp_goal"]["final_error"]
    mesh = summary["mesh"]["min_margin_m"]
    fault = summary.get("fault")
    return err * 1e3, min(summary["min_margin_m"], mesh) * 1e3, summary["time_to_converge_s"], (
        fault["kind"] if fault else "none")  # fmt: skip


def run(quick: bool) -> list[Table]:
    seconds = 3.0 if quick else 60.0
    loop = Table(
        f"{seconds:.0f} s of {SCENE} on franky-sim (FR3, libfranka protocol over loopback, franky)",
        ["rate Hz", "driver", "ticks", "deadline misses", "miss rate", "jitter median µs", "jitter p99 µs",
         "tick median µs", "tick p99 µs", "tick + I/O median µs", "tick + I/O p99 µs", "I/O median µs",
         "command-to-state latency ms", "host watchdog brakes", "fault"],
    )  # fmt: skip
    address = iter(f"127.0.77.{k}" for k in range(1, 50))
    for rate in (500, 1000):
        for process in ("host", "inline"):
            s = _on_franky_sim(next(address), [f"control.dt={1 / rate}", f"control.duration={seconds}",
                                               f"connection.process={process}"])  # fmt: skip
            L = s["loop"]
            latency = L["command_to_state_latency_s"]
            fault = s["fault"]["kind"] if s["fault"] else "none"
            loop.add(rate, process, L["ticks"], L["deadline_misses"], f"{L['miss_rate']:.3%}",
                     L["jitter_us"]["median"], L["jitter_us"]["p99"], L["tick_time_us"]["median"],
                     L["tick_time_us"]["p99"], L["loop_time_us"]["median"], L["loop_time_us"]["p99"],
                     L["io_time_us"]["median"], None if latency is None else latency * 1e3,
                     L["host"]["watchdog_brakes"], fault)  # fmt: skip
    loop.notes += [
        "One 2-core machine runs franky-sim (Python, 1 kHz MuJoCo steps), libfranka's 1 kHz thread and the "
        "control loop; no real-time kernel, no CPU isolation. A tick misses when its command is not sent by the "
        "next release; its safe command (one braking period) is sent instead.",
        "I/O: reading the robot state and sending the command (host: the state from the host process's shared "
        "memory, the command through a socket to it; inline: franky's own calls). Latency: the lag that best "
        "lines the measured joint speeds up with the targets sent.",
    ]
    side = Table(
        f"{SCENE} ({load_scenario(SCENE).control.duration:g} s, 500 Hz) on softprio's plants and on franky-sim",
        ["plant", "level", "final distance mm", "worst margin mm", "converged s", "fault"],
    )
    kinematic = run_episode(load_scenario(SCENE, ["control.duration=3"] if quick else []))
    side.add("softprio kinematic", "acceleration", *_outcome({**kinematic.summary, "fault": None}))
    mujoco = run_episode(load_scenario(SCENE, ["plant.type=mujoco", "control.level=torque",
                                              *(["control.duration=3"] if quick else [])]))  # fmt: skip
    side.add("softprio MuJoCo", "torque", *_outcome({**mujoco.summary, "fault": None}))
    robot = _on_franky_sim(next(address), ["control.duration=3"] if quick else [])
    side.add("franky-sim (FR3)", "acceleration → velocity targets", *_outcome(robot))
    side.notes += [
        "Worst margin: the smallest of the constraints' true margins and the collision meshes' margin to the "
        "ball's safety distance, on the recorded joint states (franky-sim: the robot-reported ones).",
        "softprio's MuJoCo plant reads the URDF's 0.2 N·m joint friction, which the controller does not model; "
        "franky-sim's own model has 0.25-1.14 N·m and tracks velocity targets with its own joint loops.",
    ]
    return [loop, side]
