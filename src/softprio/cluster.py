"""The local Dask cluster that campaigns, learning and the campaign bench run on."""

from __future__ import annotations

from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from dask.distributed import LocalCluster


#: Dask settings of the local workers. Each worker runs one control loop at a time, which holds
#: the interpreter lock for its whole episode; every wake-up of the worker's own event loop takes
#: the lock from it. Off or slowed down: the statistical profiler (a stack sample every 10 ms),
#: the event loop's latency tick (every 20 ms), the memory monitor (psutil every 100 ms) and the
#: system monitor (every 500 ms). Measured on the campaign bench's 16 episodes, two pairs of
#: alternating runs each: profiler off, about 5 % more episodes/s; the three intervals slowed
#: down as below, 3.92-3.99 against 3.51-3.81 episodes/s on two workers.
WORKER_CONFIG = {
    "distributed.worker.profile.enabled": False,
    "distributed.admin.tick.interval": "1s",
    "distributed.worker.memory.monitor-interval": "2s",
    "distributed.admin.system-monitor.interval": "5s",
}


def local_cluster(workers: int) -> LocalCluster:
    """``workers`` single-threaded worker processes on this machine, without a dashboard, with
    :data:`WORKER_CONFIG` (no statistical profiler, slower background polling: a control loop
    needs the interpreter lock they would take)."""
    import dask
    from dask.distributed import LocalCluster

    with dask.config.set(WORKER_CONFIG):  # the workers inherit it
        return LocalCluster(
            n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None, silence_logs=40
        )
