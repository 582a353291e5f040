"""The reconstruction step: the capture's frames into OUT/meshes, and OUT/recon.json saying what
became of each (``done``, ``kept`` complete from before, or ``skipped`` and why)."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

from data_tools.errors import CaptureError
from data_tools.files.jsonio import write_json
from data_tools.files.schema import ReconRecord, read_validated
from data_tools.pipeline.config import Execution
from data_tools.pipeline.derived import recon_starts, settle
from data_tools.reconstruction.frames import FrameOutcome, reconstruct_frames
from data_tools.reconstruction.options import ReconOptions

FRAMES_RECORD = "recon.json"


def reconstruct_step(
    capture_root: Path,
    out: Path,
    frames: list[str],
    options: ReconOptions,
    how: Execution,
    redo: bool = False,
    on_outcome: Callable[[FrameOutcome], None] = lambda outcome: None,
    on_removed: Callable[[list[str]], None] = lambda names: None,
    exclude: tuple[str, ...] = (),
    on_workers: Callable[[str], None] = lambda note: None,
) -> list[FrameOutcome]:
    """Reconstruct ``frames`` not complete in OUT yet (all of them with ``redo``), without the
    cameras ``exclude``, and record each frame's outcome; OUT must be locked and its record
    checked by the caller. What was made from meshes the step changed is removed
    (:mod:`.derived`), and ``on_removed`` told its names; ``on_workers`` is told why fewer
    local workers start than asked for."""
    recon_starts(out)
    outcomes = reconstruct_frames(
        capture_root,
        out,
        frames,
        options,
        workers=how.workers,
        scheduler=how.scheduler,
        force=redo,
        on_outcome=on_outcome,
        exclude=exclude,
        on_workers=on_workers,
    )
    write_frames_record(out, outcomes)
    removed = settle(out, recon_done=True)
    if removed:
        on_removed(removed)
    return outcomes


def write_frames_record(out: Path, outcomes: list[FrameOutcome]) -> dict:
    """OUT/recon.json: each frame's status, the earlier entries of frames outside this step
    kept, and why frames were skipped."""
    entries = {e["frame"]: e for e in _earlier_entries(Path(out) / FRAMES_RECORD)}
    for o in outcomes:
        entries[o.frame] = {
            "frame": o.frame,
            "status": o.status,
            "reason": o.reason,
            "vertices": o.vertices,
        }
    frames = sorted(entries.values(), key=lambda entry: int(entry["frame"]))
    record = {
        "frames": frames,
        "skipped": {e["frame"]: e["reason"] for e in frames if e["status"] == "skipped"},
    }
    write_json(Path(out) / FRAMES_RECORD, record)
    return record


def _earlier_entries(path: Path) -> list[dict]:
    """The frame entries of an earlier recon.json (none when it breaks its schema)."""
    if not path.is_file():
        return []
    try:
        record = read_validated(ReconRecord, path, "a recon.json")
    except CaptureError:
        return []
    return [entry.model_dump() for entry in record.frames]


def summary_line(outcomes: list[FrameOutcome], seconds: float) -> str:
    """``recon  6 frames: 4 reconstructed, 2 kept ..., 0 skipped, 12.0 s, 20.0 frames/min``."""
    done = [o for o in outcomes if o.status == "done"]
    kept = [o for o in outcomes if o.status == "kept"]
    skipped = [o for o in outcomes if o.status == "skipped"]
    rate = f", {60 * len(done) / seconds:.1f} frames/min" if done else ""
    return (
        f"recon        {len(outcomes)} frames: {len(done)} reconstructed, {len(kept)} kept "
        f"(same inputs), {len(skipped)} skipped, {seconds:.1f} s{rate}"
    )


def describe(outcome: FrameOutcome) -> str:
    """One frame's outcome for the log."""
    if outcome.status == "done":
        note = f" ({outcome.reason})" if outcome.reason else ""
        return f"done, {outcome.vertices} vertices, {outcome.seconds:.2f} s{note}"
    if outcome.status == "kept":
        return "kept (made from the same inputs)"
    return f"skipped: {outcome.reason}"
