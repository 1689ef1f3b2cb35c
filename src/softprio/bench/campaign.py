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
    return [table]
