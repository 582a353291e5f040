"""`mvcap run` (reconstruct every frame, then track), `mvcap recon` and `mvcap track` on an
output directory; resumable (docs/pipeline.md).

What they leave in OUT:

    config.toml, run.json   how OUT was made (:mod:`data_tools.pipeline.record`)
    meshes/, recon.json     the reconstruction step (:mod:`data_tools.pipeline.recon_step`)
    track.json, motion.bvh, model/    the tracking step (:mod:`data_tools.pipeline.track_step`)
    logs/run-<time>.log     one per `mvcap run`: the configuration, each frame, timings
    .mvcap-run.lock         held while a step writes here (two never write OUT at once)

Every file is written atomically, so a step killed at any moment leaves only complete files and
temporaries, which the next step removes. Everything is checked before OUT is touched: a
refused step changes nothing there.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from tqdm import tqdm

from data_tools.capture.load import Capture, load_capture
from data_tools.capture.selection import select
from data_tools.errors import CaptureError
from data_tools.files import toml
from data_tools.files.skeleton import read_skeleton
from data_tools.parallel.runner import check_scheduler, process_memory
from data_tools.pipeline.config import Execution, RunConfig
from data_tools.pipeline.log import RunLog
from data_tools.pipeline.outdir import check_apart, clear_meshes, locked, restored_on_failure
from data_tools.pipeline.recon_step import (
    FRAMES_RECORD,
    describe,
    reconstruct_step,
    summary_line,
)
from data_tools.pipeline.record import (
    CONFIG,
    STATE,
    Change,
    changes,
    config_tables,
    update_state,
    write_tables,
)
from data_tools.pipeline.track_step import is_current, track_fingerprint, track_step
from data_tools.reconstruction.files import MESHES
from data_tools.reconstruction.frames import FrameOutcome
from data_tools.reconstruction.options import ReconOptions
from data_tools.track.observations import required_skeleton, tracked_frames
from data_tools.track.outputs import existing_outputs
from data_tools.track.settings import TrackSettings
from data_tools.track.summary import progress_line
from tracking.skeleton import Skeleton


@dataclass(frozen=True)
class Plan:
    """What a run does, checked before anything is written.

    Attributes:
        capture: the loaded capture; ``skeleton``: its skeleton at the first frame.
        frames: the frame ids to reconstruct and track.
    """

    capture: Capture
    skeleton: Skeleton
    frames: list[str]


def run_pipeline(capture_root: Path, out: Path, config: RunConfig, how: Execution) -> str:
    """Reconstruct and track; returns the summary to print."""
    check_apart(capture_root, out)
    capture_root, out = Path(capture_root).resolve(), Path(out).resolve()
    plan = make_plan(capture_root, config)
    tables = config_tables(config)
    _checked(out, capture_root, tables, how.force)
    if how.scheduler is not None:
        check_scheduler(how.scheduler)
    with locked(out):
        begin(out, capture_root, tables, how.force)  # OUT re-checked under the lock
        with RunLog.open(out / config.run.logs) as log:
            log.line(f"mvcap run {capture_root} {out}")
            log.line(f"execution: {how.describe()}")
            log.block("configuration:", toml.dumps(tables))
            lines = [f"run          {out}"]
            lines += _reconstruct(out, plan, config.recon, how, log)
            lines += _track(out, plan, config.track, how, log)
            lines.append(f"log          {log.path}")
            log.line(f"driver peak resident memory {process_memory()['peak_rss_mib']} MiB")
            log.line("finished")
    return "\n".join(lines)


def make_plan(capture_root: Path, config: RunConfig) -> Plan:
    """Check the capture, the frames and the skeleton."""
    capture = _capture_with_masks(capture_root)
    frames = select(capture.frames, config.run.frames, "frames")
    if frames[0] != capture.frames[0]:
        raise CaptureError(
            f"frames {config.run.frames}: leaves out the capture's first frame "
            f"{capture.frames[0]}, which skeleton.json describes and tracking starts from"
        )
    skeleton = _skeleton(capture, capture_root / config.run.skeleton)
    return Plan(capture, skeleton, frames)


def reconstruct_capture(
    capture_root: Path,
    out: Path,
    selection: str | None,
    options: ReconOptions,
    how: Execution,
    on_outcome: Callable[[FrameOutcome, list[str]], None] = lambda outcome, frames: None,
    on_workers: Callable[[str], None] = lambda note: None,
) -> list[FrameOutcome]:
    """`mvcap recon`: the recon step alone. ``how.force`` redoes the frames that are complete
    and accepts other options than OUT's, after which OUT keeps only this step's frames.
    ``on_outcome`` is called with each frame's outcome and the frames selected, ``on_workers``
    with why fewer local workers start than asked for."""
    check_apart(capture_root, out)
    capture_root, out = Path(capture_root).resolve(), Path(out).resolve()
    frames = select(_capture_with_masks(capture_root).frames, selection)
    tables = {"recon": toml.to_dict(options)}
    _checked(out, None, tables, how.force)
    if how.scheduler is not None:
        check_scheduler(how.scheduler)
    record = (CONFIG, STATE, FRAMES_RECORD)
    with locked(out), restored_on_failure(out, record) as written:

        def seen(outcome: FrameOutcome) -> None:
            if outcome.status == "done":
                written.append(outcome.frame)
            on_outcome(outcome, frames)

        begin(out, capture_root, tables, how.force, same_capture=False)
        outcomes = reconstruct_step(
            capture_root, out, frames, options, how, how.force, seen, on_workers
        )
        if all(o.status == "skipped" for o in outcomes):
            first, more = outcomes[0], len(outcomes) - 1
            extra = f" ({more} more frames skipped)" if more else ""
            raise CaptureError(
                f"no frame reconstructed: frame {first.frame}: {first.reason}{extra}"
            )
    return outcomes


def track_capture(
    capture_root: Path,
    out: Path,
    meshes: Path,
    settings: TrackSettings,
    force: bool,
    on_frame: Callable = lambda frame, result: None,
) -> str:
    """`mvcap track`: the tracking step alone, from ``meshes``; refuses to replace earlier
    tracking outputs without ``force``. Returns the summary to print."""
    check_apart(capture_root, out)
    capture = load_capture(capture_root)
    skeleton = required_skeleton(capture)
    frames = tracked_frames(meshes, capture.frames)
    existing = existing_outputs(out)
    if existing and not force:
        raise CaptureError(
            f"{out}: already holds {', '.join(existing)} (use --force to replace them)"
        )
    fps = settings.frame_rate(capture.fps)
    fingerprint = track_fingerprint(meshes, skeleton, frames, settings, fps)
    with locked(out):
        lines = track_step(
            out, skeleton, meshes, frames, settings, fps, fingerprint, on_frame=on_frame
        )
    return "\n".join(lines)


def _checked(out: Path, capture_root: Path, tables: dict, force: bool) -> Change:
    change = changes(out, capture_root, tables)
    if change.reason and not force:
        raise CaptureError(f"{out}: {change.reason}; use --force to redo what it changes")
    return change


def begin(
    out: Path, capture_root: Path, tables: dict, force: bool, same_capture: bool = True
) -> None:
    """Check OUT against ``tables`` once more (under its lock), delete the meshes another
    configuration made, then record ``tables`` and the capture: every mesh kept in OUT is then
    one of the configuration's. ``same_capture``: OUT made from a capture at another path is
    another configuration (`mvcap recon` lets a capture move with its OUT)."""
    if _checked(out, capture_root if same_capture else None, tables, force).recon:
        clear_meshes(out)
        (out / FRAMES_RECORD).unlink(missing_ok=True)
    write_tables(out, tables)
    update_state(out, capture=str(capture_root))


def _capture_with_masks(capture_root: Path) -> Capture:
    capture = load_capture(capture_root)
    if not capture.has_masks:
        raise CaptureError(f"{capture_root}: no masks/: run `mvcap ingest {capture_root}` first")
    return capture


def _skeleton(capture: Capture, path: Path) -> Skeleton:
    if path == capture.root / "skeleton.json" and capture.skeleton is not None:
        return capture.skeleton
    if not path.is_file():
        raise CaptureError(
            f"{path}: file not found (the tracker needs the skeleton at the first frame)"
        )
    return read_skeleton(path)


def _reconstruct(
    out: Path, plan: Plan, options: ReconOptions, how: Execution, log: RunLog
) -> list[str]:
    """The recon step of a run, with a progress bar; returns its summary lines."""
    start, notes = time.perf_counter(), []
    with tqdm(
        total=len(plan.frames), desc="recon", unit="frame", disable=how.quiet, file=sys.stderr
    ) as bar:

        def on_outcome(outcome: FrameOutcome) -> None:
            bar.update()
            log.frame("recon", outcome.frame, describe(outcome))

        outcomes = reconstruct_step(
            plan.capture.root, out, plan.frames, options, how, False, on_outcome, notes.append
        )
    line = summary_line(outcomes, time.perf_counter() - start)
    notes = [f"workers      {note}" for note in notes]
    for logged in (*notes, line):
        log.line(logged)
    first = outcomes[0]
    if first.status == "skipped":
        raise CaptureError(f"frame {first.frame}, which tracking starts from: {first.reason}")
    skipped = [o for o in outcomes if o.status == "skipped"]
    partial = [o for o in outcomes if o.status == "done" and o.reason]
    return [
        *notes,
        line,
        *(f"skipped      {o.frame}: {o.reason}" for o in skipped),
        *(f"cameras      {o.frame}: {o.reason}" for o in partial),
    ]


def _track(
    out: Path, plan: Plan, settings: TrackSettings, how: Execution, log: RunLog
) -> list[str]:
    """The tracking step of a run, with progress bars, unless its outputs are current; returns
    its summary lines."""
    folder = out / MESHES
    fps = settings.frame_rate(plan.capture.fps)
    fingerprint = track_fingerprint(folder, plan.skeleton, plan.frames, settings, fps)
    if is_current(out, plan.frames, fingerprint):
        line = f"track        kept {out / 'track.json'} (its inputs are unchanged)"
        log.line(line)
        return [line]
    bars = dict(disable=how.quiet, file=sys.stderr)
    with (
        tqdm(total=len(plan.frames), desc="track", unit="frame", **bars) as frames_bar,
        tqdm(desc="solver", unit="it", leave=False, **bars) as iterations_bar,
    ):

        def on_frame(frame: str, result) -> None:
            frames_bar.update()
            log.line(f"{progress_line(frame, result)}, driver {process_memory()['rss_mib']} MiB")

        lines = track_step(
            out,
            plan.skeleton,
            folder,
            plan.frames,
            settings,
            fps,
            fingerprint,
            on_frame=on_frame,
            on_fit=lambda result: iterations_bar.update(result.iterations),
        )
    for line in lines:
        log.line(line)
    return lines
