"""Many frames of a capture reconstructed, in this process or on a Dask cluster.

Frames are independent: each task loads the capture from a path every worker can read,
reconstructs one frame and writes its files atomically (:mod:`.files`). Frames whose outputs
are complete and made from the current inputs (:mod:`.provenance`) are not submitted. A
frame that fails on bad input (an empty mask, too few cameras) is reported and skipped; the
others go on.
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from pathlib import Path

from data_tools.capture.load import Capture, load_capture
from data_tools.errors import CaptureError
from data_tools.files.digest import calibration_digest
from data_tools.parallel.memory import worker_bytes
from data_tools.parallel.runner import run_frames
from data_tools.reconstruction.files import frame_complete, write_frame
from data_tools.reconstruction.frame import reconstruct_frame
from data_tools.reconstruction.memory import RECON_BYTES_PER_PIXEL
from data_tools.reconstruction.options import ReconOptions
from data_tools.reconstruction.provenance import frame_inputs
from recon.errors import ReconError


@dataclass(frozen=True)
class FrameOutcome:
    """What happened to one frame: ``status`` is ``done``, ``kept`` (complete, made from the
    same inputs) or ``skipped``; ``reason``: why it was skipped, or for a frame done without
    some cameras, which and why."""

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
    exclude: tuple[str, ...] = (),
    on_workers: Callable[[str], None] = lambda note: None,
) -> list[FrameOutcome]:
    """Reconstruct ``frames`` into ``out/meshes``.

    Args:
        workers, scheduler: where the frames run (:func:`data_tools.parallel.runner.run_frames`).
        force: redo frames that are already complete.
        on_outcome: called as each frame finishes (for progress reporting).
        exclude: cameras left out (held out of the whole run, :meth:`Capture.without`).
        on_workers: given the note saying why fewer local workers start than asked for.

    Returns:
        One outcome per frame, in the order of ``frames``.
    """
    capture_root, out = Path(capture_root).resolve(), Path(out).resolve()
    frames = list(frames)
    capture = _capture(capture_root, _signature(capture_root)).without(exclude)
    kept = [
        f for f in frames if not force and frame_complete(out, f, frame_inputs(capture, f, options))
    ]
    done = set(kept)
    todo = [f for f in frames if f not in done]
    outcomes = [FrameOutcome(f, "kept") for f in kept]
    for outcome in outcomes:
        on_outcome(outcome)
    args = (capture_root, out, options, tuple(exclude))
    pixels = sum(cam.width * cam.height for cam in capture.cameras)
    need = worker_bytes(pixels, RECON_BYTES_PER_PIXEL)
    running = run_frames(_frame_task, todo, args, workers, scheduler, "recon", need, on_workers)
    for outcome in running:
        outcomes.append(outcome)
        on_outcome(outcome)
    order = {f: i for i, f in enumerate(frames)}
    return sorted(outcomes, key=lambda o: order[o.frame])


def _frame_task(
    frame: str, capture_root: Path, out: Path, options: ReconOptions, exclude: tuple[str, ...]
) -> FrameOutcome:
    """One frame, on whatever worker runs it; bad input skips the frame instead of failing."""
    try:
        capture = _capture(capture_root, _signature(capture_root)).without(exclude)
        inputs = frame_inputs(capture, frame, options)
        result = reconstruct_frame(capture, frame, options)
        calibration = calibration_digest(capture.cameras)
        write_frame(out, result, capture.camera_names, inputs, calibration)
    except (CaptureError, ReconError) as exc:
        return FrameOutcome(frame, "skipped", str(exc))
    left_out = f"left out {'; '.join(result.why)}" if result.why else ""
    seconds = sum(result.seconds.values())
    return FrameOutcome(frame, "done", left_out, result.mesh.n_vertices, seconds)


@functools.lru_cache(maxsize=4)
def _capture(root: Path, signature: tuple) -> Capture:
    """The capture at ``root``, loaded once per worker process while ``signature`` holds."""
    return load_capture(root)


def _signature(root: Path) -> tuple:
    """Modification times and sizes of the capture's calibration and skeleton files and of its
    image and mask folders: a long-lived worker reloads a capture that was re-ingested or
    re-calibrated at the same path (file contents are checked by the frames' digests)."""
    files = [root / name for name in ("intri.yml", "extri.yml", "skeleton.json")]
    for name in ("calibration", "images", "masks"):
        folder = root / name
        files += [folder, *sorted(folder.iterdir())] if folder.is_dir() else []
    return tuple((str(p), p.stat().st_mtime_ns, p.stat().st_size) for p in files if p.exists())
