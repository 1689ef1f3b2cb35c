"""Suite ``campaign``: episodes per second of a campaign with 1 and 2 Dask workers
(10 s UR5 episodes at 1 kHz, the compiled tick)."""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

from softprio.bench.common import Table
from softprio.campaign import run_campaign
from softprio.campaign.spec import CampaignSpec


def run(quick: bool) -> list[Table]:
    """Wall time of the same campaign on a LocalCluster of 1 and of 2 worker processes."""
    seconds, episodes = (1.0, 2) if quick else (10.0, 8)
    spec = CampaignSpec.model_validate({
        "name": "bench", "base": "paper-static-improved", "episodes": episodes, "duration": seconds,
        "vary": {"world.obstacles.ball.motion.position": {"type": "uniform", "low": [0.55, -0.22, 0.40],
                                                          "high": [0.60, -0.18, 0.45]}},
        "methods": {"qp": {"set": ["control.dt=0.001"]}},
    })  # fmt: skip
    table = Table(
        f"Campaign throughput: {episodes} episodes of {seconds:.0f} s at 1 kHz ({int(seconds * 1000)} ticks each)",
        ["workers", "wall time s", "episodes / s", "speed-up"],
    )
    base = None
    for workers in (1, 2):
        with tempfile.TemporaryDirectory() as tmp:
            t0 = time.perf_counter()
            run_campaign(spec, Path(tmp), workers=workers, progress=False)
            wall = time.perf_counter() - t0
        base = base or wall
        table.add(workers, wall, episodes / wall, base / wall)
    table.notes.append(
        "Wall time includes starting the LocalCluster (≈ 1-2 s) and each worker's first import and compilation."
    )
    return [table, _episode_table(seconds)]


#: Target of the speed issue: an episode's cost per tick against the compiled tick alone.
EPISODE_TARGET_RATIO = 1.5


def _episode_table(seconds: float) -> Table:
    """One episode in this process (no Dask): its wall time per tick against the compiled tick
    alone on the same states, and the share of the loop's parts (plant, sensor, recorder, the
    summary's post-processing) in the difference."""
    import numpy as np

    from softprio.bench.common import alternate, stats_us
    from softprio.bench.tick import recorded_states
    from softprio.fast import compile_controller
    from softprio.runs import run_episode
    from softprio.scenario import load_scenario

    overrides = ["control.dt=0.001", f"control.duration={seconds}"]
    scenario = load_scenario("paper-static-improved", overrides)
    run_episode(scenario)  # warm
    walls = []
    for _ in range(3):
        t0 = time.perf_counter()
        result = run_episode(scenario)
        walls.append(time.perf_counter() - t0)
    ticks = len(result.arrays["t"])
    per_tick = float(np.median(walls)) / ticks * 1e6
    states, ep = recorded_states("paper-static-improved", overrides)
    fast = compile_controller(ep.controller, states[0][2])
    alone = stats_us(alternate({"tick": lambda i: fast.tick(*states[i])}, len(states))["tick"])["median_us"]
    table = Table(
        f"Episode cost per tick, paper-static-improved, {seconds:.0f} s at 1 kHz, one process",
        ["episode wall s (median of 3)", "per tick µs", "compiled tick alone µs", "episode / tick"],
    )
    ratio = per_tick / alone
    table.add(float(np.median(walls)), per_tick, alone, ratio)
    table.notes.append(
        f"Target episode / tick ≤ {EPISODE_TARGET_RATIO}: {'met' if ratio <= EPISODE_TARGET_RATIO else 'NOT met'}; "
        "the episode adds the kinematic plant, the sensor model, the recorder and the summary's post-processing "
        "(margins halfway between ticks, mesh distances)."
    )
    return table
