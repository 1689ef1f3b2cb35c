"""Joint limits hold in closed loop under commands that would break them."""

from __future__ import annotations

import numpy as np
import pytest

from softprio.controller import SoftPriorityController
from softprio.limits import LimitSettings, velocity_bounds
from softprio.robot import Robot
from softprio.scene import Scene
from softprio.sim import KinematicPlant
from softprio.tasks import JointDampingTask, PostureTask
from softprio.tuners import FixedWeights, QPTuner, TuningResult, WeightProblem

DT = 0.01


def run(
    robot: Robot,
    tuner,
    level: str,
    q0: np.ndarray,
    v0: np.ndarray,
    ref: np.ndarray,
    kp: float,
    seconds: float = 3.0,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[str]]:
    tasks = [PostureTask("posture", ref, kp, 2 * np.sqrt(kp))]
    if level == "acceleration":
        tasks.append(JointDampingTask("damping", 1.0 / DT))  # can stop any joint in one tick
    ctrl = SoftPriorityController(robot, tasks, [], [], tuner, DT, level, LimitSettings())
    plant = KinematicPlant(q0, v0, DT, level)
    qs, vs, cmds, status = [], [], [], []
    for _ in range(int(seconds / DT)):
        out = ctrl.tick(plant.q.copy(), plant.v.copy(), Scene())
        plant.step(out.command)
        qs.append(plant.q.copy())
        vs.append(plant.v.copy())
        cmds.append(out.command)
        status.append(out.result.status)
    return np.array(qs), np.array(vs), np.array(cmds), status


class PreferPosture(QPTuner):
    """A QP tuner whose only wish is α_posture = 1 (cost −α₀), so the weight drops only
    where a limit forces it to."""

    def solve(self, problem: WeightProblem) -> TuningResult:
        problem.cost = -np.eye(problem.n_weights)[0]
        return super().solve(problem)


def keep_previous() -> QPTuner:
    return PreferPosture(q_rule="fixed", q_fixed=1e-3)


Q0 = np.array([0.0, -1.5, 2.6, 0.0, 0.0, 0.0])
V0 = np.array([0.0, 0.0, 2.5, 0.0, 0.0, 0.0])
REF = np.array([0.0, -1.5, 4.5, 0.0, 0.0, 0.0])  # elbow reference beyond its π limit


@pytest.mark.parametrize("level", ["acceleration", "velocity"])
def test_position_limit_holds(ur5: Robot, level: str) -> None:
    lim = ur5.limits
    q, v, cmd, status = run(ur5, keep_previous(), level, Q0, V0 if level == "acceleration" else np.zeros(6), REF, 25.0)
    assert q[:, 2].max() <= lim.q_max[2] + 1e-9
    assert np.all(np.abs(v) <= lim.v_max + 1e-9)
    if level == "acceleration":
        assert np.all(np.abs(cmd) <= lim.a_max + 1e-9)
    assert q[-1, 2] > lim.q_max[2] - 0.05  # it does get close: the limit is not over-conservative
    assert "fallback" not in status
    # The same commands with fixed weights do break the limit.
    q_fixed, *_ = run(ur5, FixedWeights(), level, Q0, V0 if level == "acceleration" else np.zeros(6), REF, 25.0)
    assert q_fixed[:, 2].max() > lim.q_max[2] + 0.05


def test_velocity_and_acceleration_limits_hold(ur5: Robot) -> None:
    lim = ur5.limits
    q0 = np.array([-3.0, -1.5, 0.0, 0.0, 0.0, 0.0])
    ref = np.array([3.0, -1.5, 0.0, 0.0, 0.0, 0.0])  # 6 rad away with k_p = 100: |q̇| would reach > 10 rad/s
    _, v_fixed, _, _ = run(ur5, FixedWeights(), "acceleration", q0, np.zeros(6), ref, 100.0)
    assert np.abs(v_fixed[:, 0]).max() > 1.5 * lim.v_max[0]
    _, v, cmd, _ = run(ur5, keep_previous(), "acceleration", q0, np.zeros(6), ref, 100.0)
    assert np.abs(v).max() <= lim.v_max.max() + 1e-9
    assert np.all(np.abs(cmd) <= lim.a_max + 1e-9)
    assert np.abs(v[:, 0]).max() > 0.9 * lim.v_max[0]


@pytest.mark.parametrize("level", ["acceleration", "velocity"])
def test_viable_states_stay_viable_when_braking(ur5: Robot, level: str, rng: np.random.Generator) -> None:
    """From any next state allowed by the viability bound, braking at a_max tick after tick
    (the plant's own integration) stops before the position limit."""
    lim = ur5.limits
    for _ in range(200):
        q = rng.uniform(lim.q_max - 1.0, lim.q_max)
        # A viable state: it can stop before the limit, q + v²/(2a) + aΔt²/8 ≤ q_max
        # (the last term: the partial last braking tick at acceleration level).
        room = np.maximum(lim.q_max - q - lim.a_max * DT * DT / 8, 0.0)
        v = np.minimum(np.sqrt(2 * lim.a_max * room), lim.v_max) * rng.uniform(0.0, 1.0, 6)
        _, v_up = velocity_bounds(q, v, lim, DT, level, viability=True)
        assert np.all(v_up >= v - lim.a_max * DT - 1e-12)  # braking at a_max is allowed
        v_next = np.minimum(v_up, v + lim.a_max * DT)  # the fastest allowed next velocity
        plant = KinematicPlant(q, v, DT, level)
        if level == "acceleration":
            plant.step((v_next - v) / DT)
        else:
            plant.step(v_next)
        for _ in range(400):
            u = np.maximum(plant.v - lim.a_max * DT, 0.0)
            plant.step((u - plant.v) / DT if level == "acceleration" else u)
            assert np.all(plant.q <= lim.q_max + 1e-12)
