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
        on_outcome: called as each frame finishes (for progress reporting).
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
    from dask.distributed import Client, LocalCluster, as_completed

    if scheduler is not None:
        cluster = None
        try:
            client = Client(scheduler, timeout="10s")
        except OSError as exc:
            raise CaptureError(f"--scheduler {scheduler}: cannot connect ({exc})") from None
    else:
        n = workers or os.cpu_count() or 1
        # One frame per process and one thread per frame: numpy's and Open3D's own thread pools
        # would otherwise oversubscribe the cores the workers already fill.
        threads = {
            var: "1" for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")
        }
        cluster = LocalCluster(
            n_workers=n,
            threads_per_worker=1,
            processes=True,
            dashboard_address=None,
            silence_logs=logging.ERROR,
            env=threads,
        )
        client = Client(cluster)
    try:
        futures = [
            client.submit(_frame_task, capture_root, out, f, options, key=f"recon-{f}", pure=False)
            for f in frames
        ]
        for future in as_completed(futures):
            yield future.result()
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


def _frame_task(capture_root: Path, out: Path, frame: str, options: ReconOptions) -> FrameOutcome:
    """One frame, on whatever worker runs it; bad input skips the frame instead of failing."""
    try:
        capture = _capture(capture_root)
        result = reconstruct_frame(capture, frame, options)
        write_frame(out, result, capture.camera_names)
    except (CaptureError, ReconError) as exc:
        return FrameOutcome(frame, "skipped", str(exc))
    return FrameOutcome(
        frame, "done", vertices=result.mesh.n_vertices, seconds=sum(result.seconds.values())
    )


@functools.lru_cache(maxsize=4)
def _capture(root: Path) -> Capture:
    return load_capture(root)
