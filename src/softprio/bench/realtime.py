"""Suite ``realtime``: an episode paced at 1 kHz wall-clock: deadline misses and jitter."""

from __future__ import annotations

import time

import numpy as np

from softprio.bench.common import Table
from softprio.fast import compile_controller
from softprio.scenario import build_episode, load_scenario

RATE_HZ = 1000.0


def run(quick: bool) -> list[Table]:
    """Pace the compiled controller + plant at 1 kHz; a tick misses when it ends after the
    next tick's release time. Jitter = release-to-start delay."""
    seconds = 2.0 if quick else 60.0
    period = 1.0 / RATE_HZ
    sc = load_scenario("paper-static-improved", [f"control.dt={period}", f"control.duration={seconds}"])
    ep = build_episode(sc)
    ctrl = compile_controller(ep.controller, ep.world.scene(0.0))
    plant, world = ep.plant, ep.world
    ctrl.tick(plant.q, plant.v, world.scene(0.0))  # warm-up: first-call dispatch, caches
    n = round(seconds * RATE_HZ)
    late, busy = np.zeros(n), np.zeros(n)
    clock = time.perf_counter
    t0 = clock() + 0.01
    for k in range(n):
        release = t0 + k * period
        while (now := clock()) < release:
            if release - now > 2e-4:
                time.sleep(release - now - 1.5e-4)  # coarse sleep, then spin the last 150 µs
        start = clock()
        out = ctrl.tick(plant.q, plant.v, world.scene(k * period))
        plant.step(out.command)
        end = clock()
        late[k], busy[k] = start - release, end - start
        if end > release + period:  # overran: skip to the next free slot, as a real loop would
            t0 += np.floor((end - release) / period) * period
    misses = int(np.sum(late + busy > period))
    table = Table(
        f"{seconds:.0f} s of paper-static-improved paced at {RATE_HZ:.0f} Hz (compiled tick + plant step)",
        ["ticks", "deadline misses", "miss rate", "jitter median µs", "jitter p99 µs", "jitter max µs",
         "busy median µs", "busy p99 µs", "busy max µs"],
    )  # fmt: skip
    table.add(
        n, misses, f"{misses / n:.3%}", np.median(late) * 1e6, np.percentile(late, 99) * 1e6, late.max() * 1e6,
        np.median(busy) * 1e6, np.percentile(busy, 99) * 1e6, busy.max() * 1e6,
    )  # fmt: skip
    table.notes.append(
        "A general-purpose shared 2-core machine, no real-time kernel or CPU isolation: misses come from "
        "the scheduler and neighbours as much as from the tick."
    )
    return [table]
