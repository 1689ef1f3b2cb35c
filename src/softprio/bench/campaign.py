"""Suite ``campaign``: episodes per second of a campaign with 1 and 2 Dask workers
(10 s UR5 episodes at 1 kHz, the compiled tick)."""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

from softprio.bench.common import Table
from softprio.campaign import run_campaign
from softprio.campaign.spec import CampaignSpec

#: Target of the speed issue: episodes per second on two workers (10 s at 1 kHz, UR5, kinematic plant).
THROUGHPUT_TARGET = 4.0


def warm_worker() -> int:
    """Run on each Dask worker before timing: import softprio and build one compiled controller
    (Numba's cache load), as any worker does before its first episode; returns the pid."""
    import os

    from softprio.fast import compile_controller
    from softprio.scenario import build_episode, load_scenario

    ep = build_episode(load_scenario("paper-static-improved", ["control.duration=0.01"]))
    compile_controller(ep.controller, ep.world.scene(0.0))
    return os.getpid()


def run(quick: bool) -> list[Table]:
    """Episodes per second of the same campaign on a LocalCluster of 1 and of 2 worker processes,
    the cluster's start-up (processes, imports, Numba cache load) timed apart."""
    from dask.distributed import Client

    from softprio.cluster import local_cluster

    seconds, episodes = (1.0, 2) if quick else (10.0, 16)
    spec = CampaignSpec.model_validate({
        "name": "bench", "base": "paper-static-improved", "episodes": episodes, "duration": seconds,
        "vary": {"world.obstacles.ball.motion.position": {"type": "uniform", "low": [0.55, -0.22, 0.40],
                                                          "high": [0.60, -0.18, 0.45]}},
        "methods": {"qp": {"set": ["control.dt=0.001"]}},
    })  # fmt: skip
    table = Table(
        f"Campaign throughput: {episodes} episodes of {seconds:.0f} s at 1 kHz ({int(seconds * 1000)} ticks each)",
        ["workers", "cluster start-up s", "wall time s", "episodes / s", "speed-up"],
    )
    base = None
    rate = 0.0
    for workers in (1, 2):
        t0 = time.perf_counter()
        cluster = local_cluster(workers)
        client = Client(cluster)
        client.run(warm_worker)
        startup = time.perf_counter() - t0
        try:
            with tempfile.TemporaryDirectory() as tmp:
                t0 = time.perf_counter()
                run_campaign(spec, Path(tmp), scheduler=cluster.scheduler_address, progress=False)
                wall = time.perf_counter() - t0
        finally:
            client.close()
            cluster.close()
        base = base or wall
        rate = episodes / wall
        table.add(workers, startup, wall, rate, base / wall)
    table.notes.append(
        f"Target ≥ {THROUGHPUT_TARGET:.0f} episodes/s on 2 workers: "
        f"{'met' if rate >= THROUGHPUT_TARGET else 'NOT met'}. "
        "Start-up (LocalCluster, each worker's import and Numba cache load, softprio.bench.campaign.warm_worker) is "
        "timed apart; the wall time is the campaign on the ready cluster: each task builds its scene and controller, "
        "runs, checks and writes its parquet file."
    )
    return [table, _episode_table(seconds), _mujoco_table(quick), _scaling_table(quick)]


def _scaling_table(quick: bool) -> Table:
    """Many short episodes on a LocalCluster of 2 workers: the wall time end to end, the
    cluster's start-up timed apart, and Dask's overhead per task against the same episodes run
    in this process (each task builds its scene and controller, runs, and writes its file)."""
    from dask.distributed import Client

    from softprio.cluster import local_cluster

    n, n_local = (40, 10) if quick else (1000, 40)
    spec = CampaignSpec.model_validate({
        "name": "scaling", "base": "paper-static-improved", "episodes": n, "duration": 0.05,
        "vary": {"world.obstacles.ball.motion.position": {"type": "uniform", "low": [0.55, -0.22, 0.40],
                                                          "high": [0.60, -0.18, 0.45]}},
        "methods": {"qp": {"set": []}},
    })  # fmt: skip
    t0 = time.perf_counter()
    cluster = local_cluster(2)
    client = Client(cluster)
    client.close()
    cluster.close()
    startup = time.perf_counter() - t0
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        run_campaign(spec, Path(tmp) / "local", episodes=n_local, workers=0, progress=False)
        local = (time.perf_counter() - t0) / n_local
        t0 = time.perf_counter()
        run_campaign(spec, Path(tmp) / "dask", episodes=n, workers=2, progress=False)
        wall = time.perf_counter() - t0
    overhead = (wall - startup) * 2 / n - local
    table = Table(
        f"Scaling: {n} episodes (5 ticks each, so that the per-task costs show) on 2 workers",
        ["episodes", "wall s", "cluster start-up s", "episodes / s", "in-process s per episode",
         "Dask overhead per task ms"],
    )  # fmt: skip
    table.add(n, wall, startup, n / wall, local, overhead * 1000)
    table.notes.append(
        "Dask overhead per task = (wall − start-up) × 2 workers / episodes − the in-process time per episode "
        f"({n_local} episodes, workers=0); it includes each worker's first import and Numba cache load."
    )
    return table


#: Target of the speed issue: an episode's cost per tick against the compiled tick alone.
EPISODE_TARGET_RATIO = 1.5
#: Interleaved rounds of the episode tables (medians over them).
ROUNDS = 5


def _episode_table(seconds: float) -> Table:
    """One episode in this process (no Dask): its wall time per tick against the compiled tick
    alone on the same states, and the share of the loop's parts (plant, sensor, recorder, the
    summary's post-processing) in the difference."""

    from softprio.bench.tick import recorded_states
    from softprio.fast import compile_controller
    from softprio.runs import run_episode
    from softprio.scenario import load_scenario

    overrides = ["control.dt=0.001", f"control.duration={seconds}"]
    scenario = load_scenario("paper-static-improved", overrides)
    run_episode(scenario)  # warm
    states, ep = recorded_states("paper-static-improved", overrides)
    fast = compile_controller(ep.controller, states[0][2])
    per_tick, loop, alone, _, _ = _interleaved(scenario, fast, states)
    table = Table(
        f"Episode cost per tick, paper-static-improved, {seconds:.0f} s at 1 kHz, one process",
        [f"episode wall s (median of {ROUNDS})", "per tick µs", "loop alone per tick µs", "post-run checks per tick µs",
         "compiled tick alone µs", "episode / tick"],
    )  # fmt: skip
    ratio = per_tick / alone
    table.add(per_tick * len(states) / 1e6, per_tick, loop, per_tick - loop, alone, ratio)
    table.notes.append(
        f"Target episode / tick ≤ {EPISODE_TARGET_RATIO}: {'met' if ratio <= EPISODE_TARGET_RATIO else 'NOT met'}; "
        "the loop adds the kinematic plant, the sensor model and the recorder to the tick; the post-run checks are "
        "the margins halfway between ticks and the mesh closest approach, each exact from the states a Lipschitz "
        "bound cannot rule out (softprio.runs.checks.margins_between_ticks, softprio.runs.mesh_check). Medians of "
        f"{ROUNDS} interleaved rounds (episode, loop alone, tick alone on the episode's recorded states)."
    )
    return table


#: Target of the speed issue for MuJoCo episodes: the episode's cost per tick against the tick
#: alone plus MuJoCo's own step cost × substeps.
MUJOCO_TARGET_RATIO = 1.2


def _interleaved(scenario, fast, states, extra=None) -> tuple[float, float, float, float, dict]:
    """Interleaved rounds of: the episode, its loop alone (no post-run checks), the compiled
    tick alone on the episode's recorded states, and ``extra()`` (a median [µs]) if given.
    Returns the medians: episode and loop per tick [µs], tick alone [µs], extra (NaN without),
    and the episode's own per-tick means [µs] of its recorded ``tick_time`` and (MuJoCo)
    ``physics_time``, medians over the rounds."""
    import numpy as np

    from softprio.bench.common import alternate, stats_us
    from softprio.runs import run_episode

    walls, loops, alones, extras, inside = [], [], [], [], {"tick_time": [], "physics_time": []}
    for _ in range(ROUNDS):
        t0 = time.perf_counter()
        result = run_episode(scenario)
        walls.append(time.perf_counter() - t0)
        for name, values in inside.items():
            if name in result.arrays:
                values.append(float(np.mean(result.arrays[name])) * 1e6)
        t0 = time.perf_counter()
        run_episode(scenario, checks=False)
        loops.append(time.perf_counter() - t0)
        alones.append(stats_us(alternate({"tick": lambda i: fast.tick(*states[i])}, len(states))["tick"])["median_us"])
        extras.append(extra() if extra is not None else float("nan"))
    ticks = len(result.arrays["t"])
    own = {name: float(np.median(values)) if values else float("nan") for name, values in inside.items()}
    return (float(np.median(walls)) / ticks * 1e6, float(np.median(loops)) / ticks * 1e6, float(np.median(alones)),
            float(np.median(extras)), own)  # fmt: skip


def _mujoco_table(quick: bool) -> Table:
    """A MuJoCo episode at torque level (ur5-static-torque) in this process: its cost per tick
    against the compiled tick alone plus MuJoCo's own step (mj_step alone, × substeps), on the
    same states, interleaved."""
    import numpy as np

    from softprio.bench.tick import recorded_states
    from softprio.fast import compile_controller
    from softprio.runs import run_episode
    from softprio.scenario import load_scenario

    # The whole episode (its 8 s): the post-run checks' share depends on how long the arm stays
    # near the obstacle, so a cut-short episode would misstate it.
    overrides = ["control.duration=0.2"] if quick else []
    scenario = load_scenario("ur5-static-torque", overrides)
    run_episode(scenario)  # warm
    states, ep = recorded_states("ur5-static-torque", overrides)
    fast = compile_controller(ep.controller, states[0][2])
    plant = ep.plant
    import mujoco as mj

    model, data, qadr, vadr = plant.model, plant.data, plant.qpos_indices, plant.qvel_indices

    def physics() -> float:
        """Median wall time [µs] of the plant's substeps from each recorded state, MuJoCo alone."""
        steps = []
        for q, v, _ in states:
            data.qpos[qadr], data.qvel[vadr] = q, v
            t0 = time.perf_counter()
            for _ in range(plant.substeps):
                mj.mj_step(model, data)
            steps.append(time.perf_counter() - t0)
        return float(np.median(steps)) * 1e6

    per_tick, loop, alone, step, own = _interleaved(scenario, fast, states, physics)
    budget = alone + step
    inside = own["tick_time"] + own["physics_time"]
    table = Table(
        f"MuJoCo episode cost per tick, ur5-static-torque (torque level, {plant.substeps} substeps of "
        f"{plant.timestep * 1000:g} ms per {ep.controller.dt * 1000:g} ms tick), one process",
        ["per tick µs", "loop alone per tick µs", "compiled tick alone µs", f"mj_step × {plant.substeps} µs",
         "tick + physics µs", "episode / (tick + physics)", "tick in the episode µs", "physics in the episode µs",
         "episode / both in the episode"],
    )  # fmt: skip
    ratio = per_tick / budget
    table.add(per_tick, loop, alone, step, budget, ratio, own["tick_time"], own["physics_time"], per_tick / inside)
    table.notes.append(
        f"Target episode / (tick + physics) ≤ {MUJOCO_TARGET_RATIO}: "
        f"{'met' if ratio <= MUJOCO_TARGET_RATIO else 'NOT met'} against the parts timed alone (hot caches); "
        f"against the same parts timed inside the episode ({per_tick / inside:.2f}): "
        f"{'met' if per_tick / inside <= MUJOCO_TARGET_RATIO else 'NOT met'}. 'In the episode' are the means of the "
        "run's own tick_time (the controller's tick) and physics_time (the compiled period: substeps, obstacle "
        "placement, contact count; MujocoPlant.period_time): interleaved with each other both run slower than "
        "alone, and the difference between the two ratios is that, not glue. The episode adds to them the recorder, "
        "the sensor read and the post-run checks: MuJoCo's clearances replayed on the recorded states where a "
        "Lipschitz bound cannot rule a tick out (softprio.runs.checks.mujoco_clearances) and the mesh closest "
        f"approach. The scene's whole {scenario.control.duration:g} s episode; medians of {ROUNDS} interleaved "
        "rounds."
    )
    return table
