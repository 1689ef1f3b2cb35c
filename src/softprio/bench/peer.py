"""Suite ``peer``: softprio (weights re-tuned by a QP every tick) against Pink
(differential IK on Pinocchio, fixed task weights) and a strict hierarchy (softprio.peers.hqp:
a lexicographic DAQP cascade on the same tasks and rows), same UR5, same states, velocity level."""

from __future__ import annotations

import numpy as np

from softprio.bench.common import Table, alternate, stats_us
from softprio.bench.tick import recorded_states
from softprio.fast import compile_controller

TARGET_RATIO = 1.0


def run(quick: bool) -> list[Table]:
    """Alternate softprio and Pink ticks on the states of a softprio velocity-level run."""
    try:
        import pink
        from pink.limits import ConfigurationLimit, VelocityLimit
        from pink.tasks import FrameTask, PostureTask
    except ImportError:
        table = Table("softprio vs Pink", ["note"])
        table.add("pin-pink is not installed: pip install 'softprio[bench]'")
        return [table]
    duration = "control.duration=1.0" if quick else "control.duration=8.0"
    states, ep = recorded_states("paper-static", ["control.level=velocity", duration])
    states = states * (1 if quick else 5)
    fast = compile_controller(ep.controller, states[0][2])
    robot = ep.robot
    model = robot.model
    data = model.createData()
    final = robot.frame_placement(states[-1][0], "tool0")
    frame_task = FrameTask("tool0", position_cost=1.0, orientation_cost=0.39)
    frame_task.set_target(final)
    posture = PostureTask(cost=1e-2)
    posture.set_target(np.array([-2.8, -2.0, -1.15, 0.0, 0.0, 0.0]))
    config = pink.Configuration(model, data, states[0][0], copy_data=False)
    limits = [ConfigurationLimit(model), VelocityLimit(model)]
    dt = ep.controller.dt

    def tick_softprio(i: int) -> None:
        q, v, scene = states[i]
        fast.tick(q, v, scene)

    def tick_pink(i: int) -> None:
        config.update(states[i][0])
        pink.solve_ik(config, [frame_task, posture], dt, solver="daqp", limits=limits)

    from softprio.peers.hqp import HierarchyController
    from softprio.scenario import build_episode

    hierarchy = HierarchyController(build_episode(ep.scenario).controller, states[0][2])

    def tick_hqp(i: int) -> None:
        hierarchy.tick(*states[i])

    calls = {"softprio": tick_softprio, "pink": tick_pink, "hqp": tick_hqp}
    try:
        from softprio.peers.mink_ik import MinkController

        mink_ep = build_episode(ep.scenario)
        mink_peer = MinkController(mink_ep.controller, states[0][2], mink_ep.world)
        calls["mink"] = lambda i: mink_peer.tick(*states[i])
    except Exception as exc:  # mink or MuJoCo missing: the row says so
        mink_missing = f"{type(exc).__name__}: {exc}"
    times = alternate(calls, len(states))
    table = Table(
        "softprio vs Pink and a strict hierarchy, UR5 at velocity level (position + orientation + posture, joint "
        "limits)",
        ["library", "what one tick does", "median µs", "p95 µs", "p99 µs", "softprio / this"],
    )
    s, p = stats_us(times["softprio"]), stats_us(times["pink"])
    ratio = s["median_us"] / p["median_us"]
    table.add(
        "softprio (compiled)",
        "3 task solves, objectives, clearance constraint, limits, weight QP (DAQP)",
        s["median_us"], s["p95_us"], s["p99_us"], 1.0,
    )  # fmt: skip
    table.add(
        f"Pink {pink.__version__}",
        "FrameTask + PostureTask, configuration + velocity limits, IK QP (DAQP)",
        p["median_us"], p["p95_us"], p["p99_us"], ratio,
    )  # fmt: skip
    h = stats_us(times["hqp"])
    table.add(
        "hqp (softprio.peers, Python)",
        "the same 3 tasks as strict priorities below the clearance and limit rows: one DAQP solve per level "
        "plus a feasibility probe",
        h["median_us"], h["p95_us"], h["p99_us"], s["median_us"] / h["median_us"],
    )  # fmt: skip
    if "mink" in times:
        k = stats_us(times["mink"])
        table.add(
            f"mink {mink_peer.version} (softprio.peers)",
            "the same 3 tasks as FrameTask / PostureTask, the clearance as a CollisionAvoidanceLimit, configuration, "
            "velocity and acceleration limits, IK QP (DAQP); objectives and margins evaluated for the record",
            k["median_us"], k["p95_us"], k["p99_us"], s["median_us"] / k["median_us"],
        )  # fmt: skip
    else:
        table.notes.append(f"mink: not measured ({mink_missing})")
    table.notes.append(
        f"Ticks alternate on the same {len(states)} states in one process. Target softprio / Pink ≤ {TARGET_RATIO}: "
        + ("met" if ratio <= TARGET_RATIO else "NOT met")
        + f" ({ratio:.2f}). Pink solves with fixed weights; softprio re-tunes its weights every tick."
    )
    return [table]
