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
from pathlib import Path

from tqdm import tqdm

from data_tools.capture.load import load_capture
from data_tools.capture.selection import CameraSelection, select
from data_tools.errors import CaptureError
from data_tools.files import toml
from data_tools.parallel.runner import check_scheduler, process_memory
from data_tools.pipeline.config import Execution, RunConfig
from data_tools.pipeline.derived import recon_starts, removal_note
from data_tools.pipeline.keypoint_step import held_out, held_out_lines, keypoint_step
from data_tools.pipeline.log import RunLog
from data_tools.pipeline.outdir import check_apart, clear_meshes, locked, restored_on_failure
from data_tools.pipeline.plan import Plan, capture_with_masks, keypoint_joints, make_plan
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
from data_tools.track.keypoints import KeypointSource
from data_tools.track.observations import required_skeleton, tracked_frames
from data_tools.track.outputs import existing_outputs
from data_tools.track.settings import TrackSettings
from data_tools.track.summary import progress_line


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
            lines = [f"run          {out}", *held_out_lines(plan.capture, config.cameras)]
            lines += _reconstruct(out, plan, config.recon, how, log)
            lines += keypoint_step(
                plan.capture, plan.skeleton, plan.frames, config.track, how.quiet, log.line
            )
            lines += _track(out, plan, config.track, how, log)
            lines.append(f"log          {log.path}")
            log.line(f"driver peak resident memory {process_memory()['peak_rss_mib']} MiB")
            log.line("finished")
    return "\n".join(lines)


def reconstruct_capture(
    capture_root: Path,
    out: Path,
    selection: str | None,
    options: ReconOptions,
    how: Execution,
    on_outcome: Callable[[FrameOutcome, list[str]], None] = lambda outcome, frames: None,
    on_removed: Callable[[list[str]], None] = lambda names: None,
    cameras: CameraSelection | None = None,
    on_workers: Callable[[str], None] = lambda note: None,
) -> list[FrameOutcome]:
    """`mvcap recon`: the recon step alone, without the ``cameras`` held out. ``how.force``
    redoes the frames that are complete and accepts other options than OUT's, after which OUT
    keeps only this step's frames. ``on_outcome`` is called with each frame's outcome and the
    frames selected, ``on_removed`` with what was made from the meshes the step changed, now
    removed, ``on_workers`` with why fewer local workers start than asked for."""
    check_apart(capture_root, out)
    cameras = cameras or CameraSelection()
    capture_root, out = Path(capture_root).resolve(), Path(out).resolve()
    capture = capture_with_masks(capture_root)
    capture.without(cameras.exclude)
    frames = select(capture.frames, selection)
    tables = {"recon": toml.to_dict(options), "cameras": toml.to_dict(cameras)}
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
            capture_root,
            out,
            frames,
            options,
            how,
            how.force,
            seen,
            on_removed,
            cameras.exclude,
            on_workers=on_workers,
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
    cameras: CameraSelection | None = None,
) -> str:
    """`mvcap track`: the tracking step alone, from ``meshes``, with the keypoints of the
    cameras not held out; refuses to replace earlier tracking outputs without ``force``.
    Returns the summary to print."""
    check_apart(capture_root, out)
    cameras = cameras or CameraSelection()
    capture = load_capture(capture_root)
    skeleton = required_skeleton(capture)
    used = capture.without(cameras.exclude)
    fps = settings.frame_rate(capture.fps)
    with locked(out):  # nothing may change the meshes between their digest and their use
        frames = tracked_frames(meshes, capture.frames)
        existing = existing_outputs(out)
        if existing and not force:
            raise CaptureError(
                f"{out}: already holds {', '.join(existing)} (use --force to replace them)"
            )
        keypoints = KeypointSource(
            used, skeleton, frames, settings, keypoint_joints(capture, skeleton)
        )
        fingerprint = track_fingerprint(meshes, skeleton, frames, settings, fps, keypoints.record)
        write_tables(out, {"cameras": toml.to_dict(cameras)})
        lines = track_step(
            out, skeleton, meshes, frames, settings, fps, fingerprint, keypoints, on_frame
        )
    return "\n".join([*held_out_lines(capture, cameras), *lines])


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
        recon_starts(out)
        clear_meshes(out)
        (out / FRAMES_RECORD).unlink(missing_ok=True)
    write_tables(out, tables)
    update_state(out, capture=str(capture_root))


def _reconstruct(
    out: Path, plan: Plan, options: ReconOptions, how: Execution, log: RunLog
) -> list[str]:
    """The recon step of a run, with a progress bar; returns its summary lines."""
    start, removed, notes = time.perf_counter(), [], []
    with tqdm(
        total=len(plan.frames), desc="recon", unit="frame", disable=how.quiet, file=sys.stderr
    ) as bar:

        def on_outcome(outcome: FrameOutcome) -> None:
            bar.update()
            log.frame("recon", outcome.frame, describe(outcome))

        outcomes = reconstruct_step(
            plan.capture.root,
            out,
            plan.frames,
            options,
            how,
            on_outcome=on_outcome,
            on_removed=lambda names: removed.extend(names),
            exclude=held_out(plan.capture, plan.used),
            on_workers=notes.append,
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
        *([f"outputs      {removal_note(removed)}"] if removed else []),
    ]


def _track(
    out: Path, plan: Plan, settings: TrackSettings, how: Execution, log: RunLog
) -> list[str]:
    """The tracking step of a run, with progress bars, unless its outputs are current; returns
    its summary lines."""
    folder = out / MESHES
    fps = settings.frame_rate(plan.capture.fps)
    keypoints = KeypointSource(plan.used, plan.skeleton, plan.frames, settings, plan.on_joints)
    fingerprint = track_fingerprint(
        folder, plan.skeleton, plan.frames, settings, fps, keypoints.record
    )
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
            keypoints,
            on_frame=on_frame,
            on_fit=lambda result: iterations_bar.update(result.iterations),
        )
    for line in lines:
        log.line(line)
    return lines
