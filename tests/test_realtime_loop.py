"""The real-time loop on softprio's own plants: the same run as the simulation in lock step, and
every fault ending in a safe stop with nothing unchecked sent (softprio.realtime)."""

from __future__ import annotations

import dataclasses
import json
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from softprio.connection.plant import PlantConnection
from softprio.errors import ConnectionLostError, ScenarioError, StartStateError
from softprio.limits import brake_step
from softprio.realtime.guard import Plausibility
from softprio.realtime.loop import CONTROL, SAFE_COMMAND, STOPPING, LoopSettings, run_on_robot
from softprio.runs import run_episode, write_run
from softprio.runs.recorder import load_run
from softprio.scenario import build_episode, load_scenario
from softprio.sim.plant import KinematicPlant

SCENE = "paper-static-improved"


def scenario(*overrides: str, duration: float = 1.0):
    return load_scenario(SCENE, [f"control.duration={duration}", *overrides])


class Recording(PlantConnection):
    """A plant connection that keeps every command it was sent, and can fail on cue."""

    def __init__(self, sc, level: str | None = None, lose_at: int | None = None, corrupt_at: int | None = None,
                 velocity_plant: bool = False) -> None:  # fmt: skip
        ep = build_episode(sc)
        plant = ep.plant
        if velocity_plant:
            plant = KinematicPlant(plant.q, plant.v, plant.dt, "velocity", ep.robot)
        super().__init__(plant, ep.robot, level or ep.controller.level)
        self.commands: list[np.ndarray] = []
        self.reads = 0
        self.lose_at, self.corrupt_at = lose_at, corrupt_at

    def read(self):
        self.reads += 1
        if self.lose_at is not None and self.reads > self.lose_at:
            raise ConnectionLostError("plant:test: the cable was pulled")
        state = super().read()
        if self.corrupt_at is not None and self.reads == self.corrupt_at:
            v = state.v.copy()
            v[1] = 1e6  # a measured speed no joint can have
            state = dataclasses.replace(state, v=v)
        return state

    def send(self, level, command, expiry):
        assert np.isfinite(command).all(), "a non-finite command reached the robot"
        self.commands.append(np.array(command))
        super().send(level, command, expiry)


class Wrapped:
    """A controller that misbehaves at one tick."""

    def __init__(self, inner, at: int, what: str) -> None:
        self.inner, self.at, self.what, self.k = inner, at, what, 0

    def tick(self, q, v, scene):
        out = self.inner.tick(q, v, scene)
        k, self.k = self.k, self.k + 1
        if self.what == "stall" and k == self.at:
            time.sleep(0.05)
        if self.what == "slow" and k >= self.at:
            time.sleep(0.025)
        if self.what == "raise" and k == self.at:
            raise RuntimeError("injected failure")
        if self.what == "nan" and k == self.at:
            return dataclasses.replace(out, command=np.full_like(out.command, np.nan))
        if self.what == "huge" and k == self.at:
            return dataclasses.replace(out, command=out.command * 1e6)
        return out


def wrap(at: int, what: str):
    return lambda ctrl: Wrapped(ctrl, at, what)


def test_lock_step_loop_reproduces_the_simulation_bit_for_bit():
    sc = scenario()
    ref = run_episode(sc)
    res = run_on_robot(sc, Recording(sc), LoopSettings(paced=False))
    assert res.summary["fault"] is None
    np.testing.assert_array_equal(res.arrays["q"], ref.arrays["q"])
    np.testing.assert_array_equal(res.arrays["alpha"], ref.arrays["alpha"])
    assert res.summary["loop"]["ticks"] == len(ref.arrays["t"])
    assert (res.arrays["phase"] == CONTROL).all()


def test_acceleration_scene_on_a_velocity_robot_sends_the_integrated_target():
    sc = scenario(duration=6.0)
    conn = Recording(sc, level="velocity", velocity_plant=True)
    res = run_on_robot(sc, conn, LoopSettings(paced=False))
    a = res.arrays
    assert res.summary["loop"]["integrated_velocity"]
    sent = np.array(conn.commands)
    # v_k = v_{k−1} + q̈_k Δt from the start's speed (zero), the robot clock advancing Δt a command
    expected = np.cumsum(a["command"] * sc.control.dt, axis=0)
    np.testing.assert_allclose(sent, expected, atol=1e-12)
    np.testing.assert_allclose(a["sent"], sent)
    # a perfect velocity robot follows it: it converges where the acceleration-level plant does
    ref = run_episode(sc)
    err = next(iter(res.summary["objectives"].values()))["final_error"]
    err_ref = next(iter(ref.summary["objectives"].values()))["final_error"]
    assert err < 2e-3 and err_ref < 2e-3


def test_a_stalled_tick_is_replaced_by_the_safe_command_and_counted():
    sc = scenario(duration=1.0)
    conn = Recording(sc)
    res = run_on_robot(sc, conn, LoopSettings(), wrap=wrap(30, "stall"))
    loop = res.summary["loop"]
    assert res.summary["fault"] is None  # one miss brakes one period; the run goes on
    assert loop["deadline_misses"] == 1 and loop["safe_commands"] == 1
    assert loop["skipped_slots"] >= 4  # a 50 ms stall at 100 Hz
    a = res.arrays
    k = int(np.flatnonzero(a["phase"] == SAFE_COMMAND)[0])
    assert k == 30 and a["deadline_miss"][k]
    # what was sent there is the braking step of the last velocity, not the late tick's command
    dt, a_max = sc.control.dt, conn.a_max
    v = a["v"][k]
    np.testing.assert_allclose(a["sent"][k], (brake_step(v, a_max, dt) - v) / dt, atol=1e-12)
    assert not np.allclose(a["sent"][k], a["command"][k])


def test_consecutive_misses_end_in_a_safe_stop():
    sc = scenario(duration=2.0)
    res = run_on_robot(sc, Recording(sc), LoopSettings(max_misses=3), wrap=wrap(40, "slow"))
    fault = res.summary["fault"]
    assert fault["kind"] == "deadline" and fault["stopped"]
    assert res.summary["loop"]["max_consecutive_misses"] == 3
    assert (res.arrays["phase"] == STOPPING).any()
    assert np.abs(res.arrays["v"][-1]).max() < 0.01


@pytest.mark.parametrize("what, kind", [("raise", "controller_exception"), ("nan", "non_finite_command"),
                                        ("huge", "implausible_command")])  # fmt: skip
def test_a_bad_tick_ends_in_a_safe_stop_without_sending_it(what, kind, tmp_path):
    sc = scenario(duration=2.0)
    conn = Recording(sc)
    res = run_on_robot(sc, conn, LoopSettings(paced=False), wrap=wrap(60, what))
    fault = res.summary["fault"]
    assert fault["kind"] == kind and fault["stopped"], fault
    a = res.arrays
    assert (a["phase"][:60] == CONTROL).all() and (a["phase"][60:] == STOPPING).all()
    # the bad tick's command was never sent: after tick 59 only braking accelerations went out
    speeds = np.abs(a["v"][60:]).max(axis=1)
    assert np.all(np.diff(speeds) <= 1e-12) and speeds[-1] < 0.01
    assert max(np.abs(c).max() for c in conn.commands[60:]) <= conn.a_max.max() + 1e-9
    write_run(res, sc, tmp_path / "run")  # a complete run folder up to the fault
    arrays, _ = load_run(tmp_path / "run" / "run.npz")
    assert len(arrays["t"]) == len(a["t"])


def test_a_measured_state_no_robot_can_be_in_is_refused():
    sc = scenario(duration=2.0)
    conn = Recording(sc, corrupt_at=50)
    res = run_on_robot(sc, conn, LoopSettings(paced=False, plausibility=Plausibility()))
    fault = res.summary["fault"]
    assert fault["kind"] == "implausible_state" and "joint 1" in fault["message"]
    # the stop braked from the last plausible speed: every command sent is within the limits
    assert max(np.abs(c).max() for c in conn.commands) <= conn.a_max.max() * 2 + 1e-9
    assert np.abs(res.arrays["v"][-1]).max() < 0.01


def test_a_stale_scene_ends_in_a_safe_stop():
    sc = scenario("sensor.rate=2.0", duration=2.0)  # a sample every 0.5 s, older than 0.2 s between
    res = run_on_robot(sc, Recording(sc), LoopSettings(paced=False, max_scene_age=0.2))
    fault = res.summary["fault"]
    assert fault["kind"] == "stale_scene" and fault["stopped"]
    assert 0.2 < fault["at_s"] <= 0.22


def test_a_lost_connection_ends_the_run_with_every_period_up_to_it(tmp_path):
    sc = scenario(duration=2.0)
    res = run_on_robot(sc, Recording(sc, lose_at=80), LoopSettings(paced=False))
    fault = res.summary["fault"]
    assert fault["kind"] == "connection_lost" and "cable" in fault["message"]
    assert len(res.arrays["t"]) == 80 - 1  # the first read is the start check
    write_run(res, sc, tmp_path / "run")
    assert (tmp_path / "run" / "summary.json").is_file()


def test_a_start_away_from_the_scenarios_start_is_refused():
    sc = scenario()
    conn = Recording(sc)
    conn.plant.q[0] += 0.3
    with pytest.raises(StartStateError, match="joint 0"):
        run_on_robot(sc, conn, LoopSettings(paced=False))


def test_a_scene_older_than_the_hold_age_inflates_every_obstacle_clearance():
    sc = scenario("sensor.rate=4.0", duration=6.0)  # a sample every 0.25 s
    never = LoopSettings(paced=False, scene_hold_age=10.0, max_scene_age=10.0)
    stale = LoopSettings(paced=False, scene_hold_age=0.05, max_scene_age=0.3, max_obstacle_speed=0.25)
    plain = run_on_robot(sc, Recording(sc), never)
    held = run_on_robot(sc, Recording(sc), stale)
    a, s = held.arrays, stale
    assert held.summary["fault"] is None and not plain.arrays["stale_inflation"].any()
    age = a["scene_age"]
    expected = np.where(age > s.scene_hold_age, s.max_obstacle_speed * np.ceil(age / s.inflation_step)
                        * s.inflation_step, 0.0)  # fmt: skip
    np.testing.assert_allclose(a["stale_inflation"], expected)
    assert 0.05 < held.summary["loop"]["max_stale_inflation_m"] <= 0.25 * 0.26
    # the tool point rides the ball's boundary in this scene: inflated, it keeps clearly away
    assert held.summary["min_margin_m"] > plain.summary["min_margin_m"] + 0.01


def test_a_robot_with_continuous_joints_reports_angles_and_runs_as_in_simulation():
    sc = load_scenario("kinova-reach", ["control.duration=1.0"])
    conn = Recording(sc)
    assert conn.read().q.shape == (6,)  # angles, not the model's (cos θ, sin θ) configuration
    conn.time = 0.0
    res = run_on_robot(sc, conn, LoopSettings(paced=False))
    ref = run_episode(sc)
    assert res.arrays["q"].shape == ref.arrays["q"].shape == (len(ref.arrays["t"]), 9)
    np.testing.assert_allclose(res.arrays["q"], ref.arrays["q"], atol=1e-9)


def _cli(*args: str) -> subprocess.CompletedProcess:
    exe = Path(sys.executable).with_name("softprio")
    return subprocess.run([str(exe), *args], capture_output=True, text=True, timeout=300)


def test_cli_runs_a_scene_on_its_own_plant_behind_the_loop(tmp_path):
    out = tmp_path / "run"
    proc = _cli("run", "paper-static-improved", "--robot", "plant", "--duration", "1", "--out", str(out))
    assert proc.returncode == 0, proc.stderr
    summary = json.loads((out / "summary.json").read_text())
    assert summary["loop"]["ticks"] == 100 and summary["loop"]["connection"] == "plant:KinematicPlant"
    assert summary["fault"] is None and (out / "loop.png").is_file()
    assert "loop: 100 ticks at 100 Hz" in proc.stdout


@pytest.mark.parametrize("robot, says", [("bogus:1.2.3.4", "expected KIND:HOST"), ("franka", "expected KIND:HOST")])
def test_cli_names_a_malformed_robot_address(robot, says):
    proc = _cli("run", "paper-static", "--robot", robot)
    assert proc.returncode == 2 and proc.stderr.count("\n") == 1 and says in proc.stderr, proc.stderr


def test_a_robot_connection_without_a_host_is_refused_naming_the_field():
    with pytest.raises(ScenarioError, match="connection"):
        load_scenario("paper-static", ["connection.type=franka"])


def test_a_robot_that_does_not_answer_is_one_line_naming_it():
    pytest.importorskip("franky")
    proc = _cli("run", "fr3-static", "--robot", "franka:127.0.99.99")
    assert proc.returncode == 2 and proc.stderr.count("\n") == 1, proc.stderr
    assert "franka:127.0.99.99" in proc.stderr


def test_the_connection_block_sets_every_loop_setting_it_names():
    from softprio.realtime.session import loop_settings

    sc = load_scenario("paper-static", ["connection.type=plant", "connection.max_misses=4",
                                        "connection.velocity_state=measured", "connection.scene_hold_age=0.1",
                                        "connection.cpus=[0]"])  # fmt: skip
    s = loop_settings(sc.connection)
    assert (s.max_misses, s.velocity_state, s.scene_hold_age, s.cpus, s.paced) == (4, "measured", 0.1, [0], True)
    assert s.max_scene_age == sc.connection.max_scene_age and s.deadline == sc.connection.deadline


def test_until_converged_ends_the_run_once_every_objective_has_held_its_tolerance():
    sc = scenario(duration=8.0)
    whole = run_on_robot(sc, Recording(sc), LoopSettings(paced=False))
    converged_at = whole.summary["time_to_converge_s"]
    assert converged_at is not None and converged_at < 7.0, "the scene converges well inside its duration"
    res = run_on_robot(sc, Recording(sc), LoopSettings(paced=False, until_converged=0.5))
    loop, dt = res.summary["loop"], sc.control.dt
    assert res.summary["fault"] is None and loop["ended"] == "converged"
    # ended on the tick that completed 0.5 s of convergence: the same ticks as the whole run up to there
    assert loop["ticks"] == round((converged_at + 0.5) / dt)
    np.testing.assert_array_equal(res.arrays["q"], whole.arrays["q"][: loop["ticks"]])
    assert res.summary["time_to_converge_s"] == pytest.approx(converged_at)
    assert whole.summary["loop"]["ended"] == "duration"


def test_until_converged_on_a_simulation_or_a_scene_without_objectives_is_refused():
    with pytest.raises(ScenarioError, match="until_converged"):
        load_scenario("paper-static", ["connection.until_converged=0.5"])
    sc = scenario("objectives=[]", "safety.recover=false")
    with pytest.raises(ScenarioError, match="no objectives"):
        run_on_robot(sc, Recording(sc), LoopSettings(paced=False, until_converged=0.5))
