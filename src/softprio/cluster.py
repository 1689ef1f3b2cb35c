"""The local Dask cluster that campaigns, learning and the campaign bench run on."""

from __future__ import annotations

from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from dask.distributed import LocalCluster


def local_cluster(workers: int) -> LocalCluster:
    """``workers`` single-threaded worker processes on this machine, without a dashboard and
    without Dask's statistical profiler: each worker's profiling thread samples the running
    task's stack every 10 ms, taking the interpreter lock from a control loop that needs it
    (measured: about 5 % more campaign episodes per second without it)."""
    import dask
    from dask.distributed import LocalCluster

    with dask.config.set({"distributed.worker.profile.enabled": False}):  # the workers inherit it
        return LocalCluster(
            n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None, silence_logs=40
        )
