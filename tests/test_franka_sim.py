"""The Franka connection end to end: franky-sim (a MuJoCo FR3 behind the libfranka protocol) as
the robot, started as a process of its own per test, softprio driving it through franky.

Every speed checked here is franky-sim's own: its ``--trace`` file has the largest joint speed
of every 1 ms simulation step, whoever was connected."""

from __future__ import annotations

import dataclasses
import itertools
import json
import os
import select
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("franky", reason="the Franka connection needs franky-control (softprio[robot])")
pytest.importorskip("franky_sim", reason="these tests need franky-sim (softprio[robot])")

from softprio.realtime.session import run_connected
from softprio.scenario import load_scenario

pytestmark = pytest.mark.slow
#: A loopback address per test: a server from an earlier test may still be closing its port.
ADDRESSES = (f"127.0.42.{k}" for k in itertools.count(1))


@dataclasses.dataclass
class Sim:
    host: str
    proc: subprocess.Popen
    trace: Path

    def speeds(self) -> np.ndarray:
        """(steps, 2): monotonic time [s] and the largest joint speed [rad/s] of each step."""
        rows = [line.split() for line in self.trace.read_text().splitlines() if line.count(" ") == 1]
        return np.array(rows, dtype=float).reshape(-1, 2)

    def wait_until_moving(self, speed: float, timeout: float = 30.0) -> None:
        """Until the arm's fastest joint goes faster than ``speed`` [rad/s]: mid-motion."""
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            time.sleep(0.02)
            s = self.speeds()
            if len(s) and s[-1, 1] > speed:
                return
        pytest.fail("the arm never moved")


@pytest.fixture
def franky_sim(tmp_path):
    host = next(ADDRESSES)
    trace = tmp_path / "franky-sim-trace.txt"
    proc = subprocess.Popen([sys.executable, "-m", "softprio.connection.frankysim", "--host", host, "--trace",
                             str(trace)], stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)  # fmt: skip
    ready, _, _ = select.select([proc.stdout], [], [], 60.0)
    line = proc.stdout.readline() if ready else ""
    if "serving" not in line:
        proc.kill()
        pytest.fail(f"franky-sim did not start: {line!r} {proc.stdout.read() if proc.poll() is not None else ''}")
    yield Sim(host, proc, trace)
    proc.send_signal(signal.SIGINT)
    try:
        proc.wait(10)
    except subprocess.TimeoutExpired:
        proc.kill()


def softprio(*args: str, **kw) -> subprocess.Popen:
    exe = Path(sys.executable).with_name("softprio")
    return subprocess.Popen([str(exe), *args], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, **kw)


def hosts_alive(address: str) -> list[int]:
    """Pids of host processes still driving ``address``."""
    out = subprocess.run(["pgrep", "-f", f"softprio.connection.host .*--host {address}"], capture_output=True,
                         text=True).stdout  # fmt: skip
    return [int(p) for p in out.split()]


def test_fr3_static_reaches_the_goal_on_franky_sim_with_every_mesh_clear(franky_sim, tmp_path):
    out = tmp_path / "run"
    # Until converged, within 60 s of wall time: franky-sim steps slower than the wall clock on a loaded
    # 2-core machine (0.33-0.9× seen) and a loop starved of the CPU misses deadlines (up to 27 % seen, each
    # a braking period), so the scene's 3.5 s to converge at real time took up to 32 s there.
    proc = softprio("run", "fr3-static", "--robot", f"franka:{franky_sim.host}", "--out", str(out), "--no-figures",
                    "--duration", "60", "--until-converged", "0.5")  # fmt: skip
    stdout, stderr = proc.communicate(timeout=180)
    assert proc.returncode == 0, stderr
    summary = json.loads((out / "summary.json").read_text())
    assert summary["fault"] is None
    assert summary["scene_source"].startswith("the scenario's world")
    assert summary["loop"]["ended"] == "converged", summary["loop"]
    distance = summary["objectives"]["distance_fr3_hand_tcp_goal"]["final_error"]
    assert distance <= 0.005, f"{distance * 1000:.1f} mm from the goal"
    # every collision mesh against the ball's centre, on the robot-reported joint states
    worst = summary["mesh"]["min_margin_m"]
    assert worst is not None and worst >= -1e-3, f"a mesh went {-worst * 1000:.1f} mm inside the safety distance"
    assert summary["min_margin_m"] >= -1e-3
    loop = summary["loop"]
    assert loop["connection"] == f"franka:{franky_sim.host}" and loop["integrated_velocity"]
    assert loop["host"]["forwarded"] > 0.9 * loop["ticks"]
    assert "loop:" in stdout


def test_sigkill_of_the_controller_mid_motion_brings_the_arm_to_rest(franky_sim, tmp_path):
    proc = softprio("run", "fr3-static", "--robot", f"franka:{franky_sim.host}", "--out", str(tmp_path / "run"),
                    "--no-figures")  # fmt: skip
    assert "running" in proc.stdout.readline()
    franky_sim.wait_until_moving(0.2)
    os.kill(proc.pid, signal.SIGKILL)
    killed = time.monotonic()
    proc.wait(5)
    # In franky-sim's own time (1 ms steps): on a loaded machine it steps at a third of the wall
    # clock or less, so "0.2 s after the kill" is 200 of its steps, not 0.2 s of wall time.
    end = time.monotonic() + 20.0
    while time.monotonic() < end:
        s = franky_sim.speeds()
        if np.sum(s[:, 0] > killed) >= 800:
            break
        time.sleep(0.1)
    before = s[(s[:, 0] > killed - 0.05) & (s[:, 0] <= killed)]
    after = s[s[:, 0] > killed][200:]
    assert before[:, 1].max() > 0.1, "it was moving when the controller was killed"
    assert len(after) >= 600, "franky-sim kept stepping"
    assert after[:, 1].max() < 0.01, f"still moving at {after[:, 1].max():.3f} rad/s 200 steps after the kill"
    time.sleep(1.0)
    assert not hosts_alive(franky_sim.host), "the host process outlived its controller"


class Stall:
    def __init__(self, inner, at: int, what: str) -> None:
        self.inner, self.at, self.what, self.k = inner, at, what, 0

    def tick(self, q, v, scene):
        out = self.inner.tick(q, v, scene)
        self.k += 1
        if self.k == self.at and self.what == "stall":
            time.sleep(0.05)
        if self.k == self.at and self.what == "nan":
            out = dataclasses.replace(out, command=np.full_like(out.command, np.nan))
        return out


def scene(host: str, duration: float):
    return load_scenario("fr3-static", ["connection.type=franka", f"connection.host={host}",
                                        f"control.duration={duration}"])  # fmt: skip


def test_a_50_ms_stall_in_the_tick_sends_the_safe_command_and_the_host_brakes(franky_sim):
    result = run_connected(scene(franky_sim.host, 2.0), wrap=lambda c: Stall(c, 400, "stall"))
    loop = result.summary["loop"]
    assert result.summary["fault"] is None, result.summary["fault"]
    assert loop["safe_commands"] >= 1 and loop["deadline_misses"] >= 1
    assert loop["skipped_slots"] >= 20  # 50 ms at 500 Hz
    assert loop["host"]["watchdog_brakes"] >= 1  # 10 ms without a command during the stall
    a = result.arrays
    k = int(np.flatnonzero(a["deadline_miss"])[0])
    assert a["phase"][k] == 1  # SAFE_COMMAND: the late tick's own command was never sent
    assert np.abs(a["sent"][k]).max() <= np.abs(a["sent"][k - 1]).max()  # it brakes, never speeds up


def test_a_non_finite_command_never_reaches_the_robot(franky_sim):
    result = run_connected(scene(franky_sim.host, 3.0), wrap=lambda c: Stall(c, 400, "nan"))
    fault = result.summary["fault"]
    assert fault["kind"] == "non_finite_command" and fault["stopped"], fault
    loop = result.summary["loop"]
    assert loop["host"]["refused"] == 0  # nothing non-finite even reached the host
    assert np.isfinite(result.arrays["sent"]).all()
    s = franky_sim.speeds()
    assert s[-200:, 1].max() < 0.01  # at rest at the end


def test_a_lost_connection_ends_the_run_with_one_line_and_a_complete_folder(franky_sim, tmp_path):
    out = tmp_path / "run"
    proc = softprio("run", "fr3-static", "--robot", f"franka:{franky_sim.host}", "--out", str(out), "--no-figures")
    assert "running" in proc.stdout.readline()
    franky_sim.wait_until_moving(0.2)
    time.sleep(0.5)
    franky_sim.proc.kill()
    _, stderr = proc.communicate(timeout=60)
    assert proc.returncode == 3, stderr
    lines = [ln for ln in stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("softprio: error: connection_lost"), stderr
    summary = json.loads((out / "summary.json").read_text())
    assert summary["fault"]["kind"] == "connection_lost"
    assert summary["ticks"] > 100  # every period up to the loss is in the folder
