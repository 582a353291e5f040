"""Running per-frame reconstruction in-process or on a Dask cluster, one code path for both.

Frames are independent: each task loads the capture from a path every worker can read,
reconstructs one frame and writes its files atomically (``data_tools.reconstruct``). Frames
whose outputs are already complete are not submitted. A frame that fails on bad input (an
empty mask, too few cameras) is reported and skipped; the others go on.
"""

from __future__ import annotations

import functools
import logging
import os
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from pathlib import Path

from data_tools.capture import Capture, load_capture
from data_tools.errors import CaptureError
from data_tools.reconstruct import ReconOptions, frame_complete, reconstruct_frame, write_frame
from recon.errors import ReconError

WAIT_FOR_WORKERS_S = 60


@dataclass(frozen=True)
class FrameOutcome:
    """What happened to one frame: ``status`` is ``done``, ``kept`` (complete before) or
    ``skipped`` (with the ``reason``)."""

    frame: str
    status: str
    reason: str = ""
    vertices: int = 0
    seconds: float = 0.0


def reconstruct_frames(
    capture_root: Path,
    out: Path,
    frames: Iterable[str],
    options: ReconOptions,
    workers: int | None = None,
    scheduler: str | None = None,
    force: bool = False,
    on_outcome: Callable[[FrameOutcome], None] = lambda outcome: None,
) -> list[FrameOutcome]:
    """Reconstruct ``frames`` into ``out/meshes``.

    Args:
        workers: local processes; ``1`` runs in this process, ``None`` one per core.
        scheduler: address of an existing Dask scheduler (``tcp://host:port``); then
            ``workers`` is ignored and the cluster's workers do the work.
        force: redo frames that are already complete.
        on_outcome: called as each frame finishes (for progress reporting).

    Returns:
        One outcome per frame, in the order of ``frames``.
    """
    capture_root, out = Path(capture_root).resolve(), Path(out).resolve()
    frames = list(frames)
    kept = [f for f in frames if not force and frame_complete(out, f)]
    todo = [f for f in frames if f not in kept]
    outcomes = [FrameOutcome(f, "kept") for f in kept]
    for outcome in outcomes:
        on_outcome(outcome)
    if todo and scheduler is None and workers == 1:
        results = (_frame_task(capture_root, out, f, options) for f in todo)
    elif todo:
        results = _on_dask(capture_root, out, todo, options, workers, scheduler)
    else:
        results = iter(())
    for outcome in results:
        outcomes.append(outcome)
        on_outcome(outcome)
    order = {f: i for i, f in enumerate(frames)}
    return sorted(outcomes, key=lambda o: order[o.frame])


def _on_dask(capture_root, out, frames, options, workers, scheduler):
    """Outcomes as the frames finish on a Dask cluster (a new local one, or ``scheduler``'s)."""
    from dask.distributed import Client, as_completed
    from distributed.scheduler import KilledWorker

    if scheduler is not None:
        cluster = None
        client = _connect(scheduler)
    else:
        cluster = local_cluster(workers or len(os.sched_getaffinity(0)))
        client = Client(cluster)
    try:
        futures = [
            client.submit(_frame_task, capture_root, out, f, options, key=f"recon-{f}", pure=False)
            for f in frames
        ]
        for future in as_completed(futures):
            try:
                yield future.result()
            except KilledWorker:
                raise CaptureError(
                    f"{future.key}: the Dask worker running it died, on every retry (out of "
                    "memory? give fewer --workers)"
                ) from None
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


def local_cluster(workers: int):
    """A LocalCluster of ``workers`` processes of one thread each."""
    from dask.distributed import LocalCluster

    # One frame per process and one thread per frame: numpy's and Open3D's own thread pools
    # would otherwise oversubscribe the cores the workers already fill.
    threads = {var: "1" for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")}
    return LocalCluster(
        n_workers=workers,
        threads_per_worker=1,
        processes=True,
        # The scheduler serves HTTP in any case: a free port, as 8787 may be another cluster's.
        dashboard_address=":0",
        silence_logs=logging.CRITICAL,  # shutdown races log tracebacks at ERROR level
        env=threads,
    )


def check_scheduler(scheduler: str) -> None:
    """Refuse a scheduler that cannot be reached or has no worker, before a run writes."""
    _connect(scheduler).close()


def _connect(scheduler: str):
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


def _frame_task(capture_root: Path, out: Path, frame: str, options: ReconOptions) -> FrameOutcome:
    """One frame, on whatever worker runs it; bad input skips the frame instead of failing."""
    try:
        capture = _capture(capture_root, _signature(capture_root))
        result = reconstruct_frame(capture, frame, options)
        write_frame(out, result, capture.camera_names)
    except (CaptureError, ReconError) as exc:
        return FrameOutcome(frame, "skipped", str(exc))
    return FrameOutcome(
        frame, "done", vertices=result.mesh.n_vertices, seconds=sum(result.seconds.values())
    )


@functools.lru_cache(maxsize=4)
def _capture(root: Path, signature: tuple) -> Capture:
    """The capture at ``root``, loaded once per worker process while ``signature`` holds."""
    return load_capture(root)


def _signature(root: Path) -> tuple:
    """Modification times of the capture's folders and calibration files: a long-lived worker
    reloads a capture that was re-ingested or re-calibrated at the same path."""
    names = ("calibration", "images", "masks", "intri.yml", "extri.yml", "skeleton.json")
    return tuple(
        (root / name).stat().st_mtime_ns if (root / name).exists() else 0 for name in names
    )
