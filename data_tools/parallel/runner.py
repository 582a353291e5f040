"""One task per frame, run in this process or on a Dask cluster, one code path for both.

A task is a module-level function ``task(frame, *args)`` whose arguments every worker can
unpickle; it does its own I/O (paths that every worker reads and writes alike) and returns a
small result. Results come back as the frames finish.
"""

from __future__ import annotations

import logging
import os
import resource
import signal
import socket
import threading
import time
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from typing import TypeVar

from data_tools.errors import CaptureError
from data_tools.parallel.memory import WORKER_BASE_BYTES, free_memory

WAIT_FOR_WORKERS_S = 60
CONNECT_S = 5
HANDSHAKE_S = CONNECT_S + 2
INTERRUPTS = (signal.SIGINT, signal.SIGTERM)
R = TypeVar("R")


def run_frames(
    task: Callable[..., R],
    frames: Sequence[str],
    args: tuple = (),
    workers: int | None = None,
    scheduler: str | None = None,
    name: str = "task",
    worker_bytes: int = WORKER_BASE_BYTES,
    told: Callable[[str], None] = lambda note: None,
) -> Iterator[R]:
    """``task(frame, *args)`` for each frame, yielded as each finishes.

    Args:
        workers: local processes; ``1`` runs in this process, ``None`` one per core. No more
            start than there are frames, nor than the free memory holds at ``worker_bytes``
            each (what one needs to run a task); ``told`` is given the note that says so.
        scheduler: address of an existing Dask scheduler (``tcp://host:port``); then
            ``workers`` is ignored and the cluster's workers do the work.
        name: prefix of the Dask task keys (``<name>-<frame>``), shown in its dashboard.
    """
    if not frames:
        return iter(())
    if scheduler is None:
        workers = _capped(workers, len(frames), worker_bytes, told)
    if scheduler is None and workers == 1:
        return (task(frame, *args) for frame in frames)
    return _on_dask(task, frames, args, workers, scheduler, name)


def _capped(workers: int | None, tasks: int, worker_bytes: int, told) -> int:
    """The local workers to start for ``tasks``: ``workers`` (``None``: one per core), no more
    than the tasks nor than the free memory holds; ``told`` why, when that is fewer."""
    asked = workers or len(os.sched_getaffinity(0))
    free = free_memory()
    limits = {
        f"one per frame to do ({tasks})": tasks,
        f"as many as the {free / 2**30:.1f} GiB of free memory holds at "
        f"{worker_bytes / 2**20:.0f} MiB a worker": max(1, free // worker_bytes),
    }
    why, count = min(limits.items(), key=lambda limit: limit[1])
    if count >= asked:
        return asked
    what = f"--workers {workers}" if workers else f"one worker per core ({asked})"
    told(f"{what}: {'in this process' if count == 1 else f'{count} local workers'}, {why}")
    return count


def _on_dask(task, frames, args, workers, scheduler, name):
    from dask.distributed import Client, as_completed
    from distributed.scheduler import KilledWorker

    from data_tools.parallel.worker_setup import QuietNativeImports

    if scheduler is not None:
        cluster = None
        client = connect(scheduler)
    else:
        cluster = local_cluster(workers)
        client = Client(cluster)
    try:
        client.register_plugin(QuietNativeImports(), name="mvcap-native-imports")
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

    rss = round(psutil.Process().memory_info().rss / 2**20, 1)
    # Linux updates the high-water mark lazily: it may lag the resident size just read.
    peak = round(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024, 1)
    return {
        "host": socket.gethostname(),
        "pid": os.getpid(),
        "rss_mib": rss,
        "peak_rss_mib": max(peak, rss),
    }


def local_cluster(workers: int):
    """A LocalCluster of ``workers`` processes of one thread each, which ignore Ctrl-C and
    SIGTERM.

    Both reach every process of a group (the terminal's, a job's); a worker that took one would
    print its traceback, or die under a scheduler that then logs its lost connection. An
    ignored signal stays ignored in a child, so the worker processes are spawned while this
    process ignores them, for as long as their start takes (a fraction of a second: not their
    imports); the signal then reaches only mvcap, which stops the run and closes the cluster
    (which asks each worker to stop, then kills it).
    """
    import dask
    from dask.distributed import LocalCluster

    # One frame per process and one thread per frame: numpy's and Open3D's own thread pools
    # would otherwise oversubscribe the cores the workers already fill.
    threads = {var: "1" for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")}
    # Dask's statistical profiler keeps a call tree per second of work, the last 1000 of
    # them: a worker's memory grew 0.07 MB per frame with it (bench long_run). The workers
    # take the configuration of the process that starts them.
    with dask.config.set({"distributed.worker.profile.enabled": False}):
        cluster = LocalCluster(
            n_workers=0,
            threads_per_worker=1,
            processes=True,
            # The scheduler serves HTTP in any case: a free port, as 8787 may be another's.
            dashboard_address=":0",
            silence_logs=logging.CRITICAL,  # shutdown races log tracebacks at ERROR level
            env=threads,
        )
        try:
            with _interrupts_ignored():
                cluster.scale(workers)
                _wait_for_processes(workers)
            cluster.wait_for_workers(workers, timeout=WAIT_FOR_WORKERS_S)
        except BaseException as exc:
            cluster.close()
            if isinstance(exc, TimeoutError):
                raise CaptureError(
                    f"the {workers} local Dask workers did not start within {WAIT_FOR_WORKERS_S} s"
                ) from None
            raise
    return cluster


def _wait_for_processes(count: int, timeout: float = WAIT_FOR_WORKERS_S) -> None:
    """Return once this process has ``count`` worker processes (multiprocessing's spawned
    children), or after ``timeout`` seconds."""
    import psutil

    me, deadline = psutil.Process(), time.monotonic() + timeout
    while time.monotonic() < deadline:
        spawned = [c for c in me.children() if "spawn_main" in " ".join(_cmdline(c))]
        if len(spawned) >= count:
            return
        time.sleep(0.02)


def _cmdline(process) -> list[str]:
    import psutil

    try:
        return process.cmdline()
    except psutil.Error:  # it ended, or is not ours to read
        return []


@contextmanager
def _interrupts_ignored() -> Iterator[None]:
    """Ignore SIGINT and SIGTERM in this process while the block runs (in the main thread
    only)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = {number: signal.signal(number, signal.SIG_IGN) for number in INTERRUPTS}
    try:
        yield
    finally:
        for number, handler in previous.items():
            signal.signal(number, handler)


def check_scheduler(scheduler: str) -> None:
    """Refuse a scheduler that cannot be reached or has no worker, before a run writes."""
    connect(scheduler).close()


def connect(scheduler: str):
    """A client of the scheduler at ``scheduler`` (``tcp://host:port`` or ``host:port``) once
    it has at least one worker."""
    from dask.distributed import Client

    scheme, _, rest = scheduler.rpartition("://")
    if scheme not in ("", "tcp") or not rest:
        raise CaptureError(
            f"--scheduler {scheduler}: expected tcp://HOST:PORT (tls:// needs certificates "
            "and ucx:// the UCX transport, neither of which mvcap sets up)"
        )
    _handshake(scheduler)
    try:
        client = Client(scheduler, timeout=f"{CONNECT_S}s")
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


def _handshake(scheduler: str) -> None:
    """Refuse an address where no Dask scheduler answers Dask's handshake soon after
    connecting. Dask's own connect timeout ends once TCP connects and its reading of the
    reply has none: something else listening there (an HTTP server) hangs it for ever."""
    import asyncio

    from distributed.comm import connect as open_comm

    async def greet() -> None:
        comm = await open_comm(scheduler, timeout=CONNECT_S)
        await comm.close()

    try:
        asyncio.run(asyncio.wait_for(greet(), HANDSHAKE_S))
    except (TimeoutError, asyncio.TimeoutError):
        why = f"gave no Dask handshake within {HANDSHAKE_S} s"
    except (OSError, ValueError) as exc:
        raise CaptureError(f"--scheduler {scheduler}: cannot connect ({exc})") from None
    except Exception:  # whatever the reading of a reply in another protocol raises
        why = "answered in another protocol than Dask's"
    else:
        return
    raise CaptureError(
        f"--scheduler {scheduler}: something listens there but {why}: is it the address a "
        "`dask scheduler` printed?"
    )
