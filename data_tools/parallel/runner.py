"""One task per frame, run in this process or on a Dask cluster, one code path for both.

A task is a module-level function ``task(frame, *args)`` whose arguments every worker can
unpickle; it does its own I/O (paths that every worker reads and writes alike) and returns a
small result. Results come back as the frames finish.
"""

from __future__ import annotations

import logging
import os
import resource
import socket
from collections.abc import Callable, Iterator, Sequence
from typing import TypeVar

from data_tools.errors import CaptureError

WAIT_FOR_WORKERS_S = 60
R = TypeVar("R")


def run_frames(
    task: Callable[..., R],
    frames: Sequence[str],
    args: tuple = (),
    workers: int | None = None,
    scheduler: str | None = None,
    name: str = "task",
) -> Iterator[R]:
    """``task(frame, *args)`` for each frame, yielded as each finishes.

    Args:
        workers: local processes; ``1`` runs in this process, ``None`` one per core.
        scheduler: address of an existing Dask scheduler (``tcp://host:port``); then
            ``workers`` is ignored and the cluster's workers do the work.
        name: prefix of the Dask task keys (``<name>-<frame>``), shown in its dashboard.
    """
    if not frames:
        return iter(())
    if scheduler is None and workers == 1:
        return (task(frame, *args) for frame in frames)
    return _on_dask(task, frames, args, workers, scheduler, name)


def _on_dask(task, frames, args, workers, scheduler, name):
    from dask.distributed import Client, as_completed
    from distributed.scheduler import KilledWorker

    if scheduler is not None:
        cluster = None
        client = connect(scheduler)
    else:
        cluster = local_cluster(workers or len(os.sched_getaffinity(0)))
        client = Client(cluster)
    try:
        done = as_completed(
            [
                client.submit(task, frame, *args, key=f"{name}-{frame}", pure=False)
                for frame in frames
            ]
        )
        # as_completed lets go of each future it yields, and it is released once read, so that
        # no worker keeps the results of a long run.
        for future in done:
            try:
                yield future.result()
            except KilledWorker:
                raise CaptureError(
                    f"{future.key}: the Dask worker running it died, on every retry (out of "
                    "memory? give fewer --workers)"
                ) from None
            finally:
                future.release()
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


def process_memory() -> dict:
    """This process's host, pid, resident memory now and at its peak (MiB): what a task
    records about the worker that ran it."""
    import psutil

    return {
        "host": socket.gethostname(),
        "pid": os.getpid(),
        "rss_mib": round(psutil.Process().memory_info().rss / 2**20, 1),
        "peak_rss_mib": round(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024, 1),
    }


def local_cluster(workers: int):
    """A LocalCluster of ``workers`` processes of one thread each."""
    import dask
    from dask.distributed import LocalCluster

    # One frame per process and one thread per frame: numpy's and Open3D's own thread pools
    # would otherwise oversubscribe the cores the workers already fill.
    env = {var: "1" for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")}
    # Dask's statistical profiler keeps a call tree per second of work, the last 1000 of
    # them: a worker's memory grew 0.07 MB per frame with it (bench long_run). The workers
    # take the configuration of the process that starts them.
    with dask.config.set({"distributed.worker.profile.enabled": False}):
        return LocalCluster(
            n_workers=workers,
            threads_per_worker=1,
            processes=True,
            # The scheduler serves HTTP in any case: a free port, as 8787 may be another cluster's.
            dashboard_address=":0",
            silence_logs=logging.CRITICAL,  # shutdown races log tracebacks at ERROR level
            env=env,
        )


def check_scheduler(scheduler: str) -> None:
    """Refuse a scheduler that cannot be reached or has no worker, before a run writes."""
    connect(scheduler).close()


def connect(scheduler: str):
    """A client of the scheduler at ``scheduler`` once it has at least one worker."""
    from dask.distributed import Client

    try:
        client = Client(scheduler, timeout="5s")
    except (OSError, ValueError) as exc:
        raise CaptureError(f"--scheduler {scheduler}: cannot connect ({exc})") from None
    try:
        client.wait_for_workers(1, timeout=WAIT_FOR_WORKERS_S)
    except TimeoutError:
        client.close()
        raise CaptureError(
            f"--scheduler {scheduler}: no worker joined within {WAIT_FOR_WORKERS_S} s "
            "(start some with `dask worker " + scheduler + "`)"
        ) from None
    return client
