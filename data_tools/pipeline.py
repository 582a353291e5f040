"""`mvcap run`: reconstruct every frame (in-process or on a Dask cluster), then track; resumable.

What a run leaves in OUT (see docs/pipeline.md):

    config.toml          the resolved configuration (:class:`RunConfig`), the layout --config reads
    run.json             the capture it was made from and the fingerprint of the tracking inputs
    meshes/              per-frame outputs of :mod:`data_tools.reconstruct`
    track.json, motion.bvh, model/    the tracking outputs of :mod:`data_tools.commands.track`
    logs/run-<time>.log  one per run: the configuration, each frame's outcome and timings
    .mvcap-run.lock      held while a run writes here (two runs never write OUT at once)

Every file is written to a temporary name and renamed, so a run killed at any moment leaves only
complete files and temporaries, which the next run removes. A second run keeps the frames that
are complete and reruns the tracking step only when its inputs or outputs changed.
"""

from __future__ import annotations

import dataclasses
import fcntl
import hashlib
import json
import os
import re
import shutil
import sys
import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path

from tqdm import tqdm

from data_tools import config as toml_config
from data_tools.capture import Capture, load_capture
from data_tools.commands import track as track_step
from data_tools.errors import CaptureError
from data_tools.frames_runner import FrameOutcome, check_scheduler, reconstruct_frames
from data_tools.jsonio import read_json, write_json
from data_tools.reconstruct import ReconOptions
from data_tools.runlog import RunLog
from data_tools.selection import select
from data_tools.skeleton_io import read_skeleton, skeleton_to_dict
from data_tools.track_io import read_track
from recon.mesh_io import MeshFormatError, read_ply
from tracking.skeleton import Skeleton
from tracking.tracker import Tracker

CONFIG = "config.toml"
STATE = "run.json"
LOCK = ".mvcap-run.lock"
# Keys of config.toml that do not change results, so a rerun may change them freely.
NOT_COMPARED = ("run.logs",)
_TEMPORARY = re.compile(r"^\..+\.(tmp\d+|partial-\d+|old-\d+)$")


@dataclass(frozen=True)
class RunOptions:
    """The ``[run]`` table.

    Attributes:
        frames: Python slice over the capture's frames (``None``: all); it must keep the first
            frame, which skeleton.json describes and the tracker starts from.
        skeleton: the skeleton file, relative to the capture (default ``skeleton.json``).
        logs: the folder of the run logs, relative to OUT (default ``logs``).
    """

    frames: str | None = None
    skeleton: str = "skeleton.json"
    logs: str = "logs"


@dataclass(frozen=True)
class RunConfig:
    """Every parameter of a run: ``[run]``, ``[recon]`` (:class:`ReconOptions`) and
    ``[track]`` (:class:`data_tools.commands.track.TrackSettings`)."""

    run: RunOptions = field(default_factory=RunOptions)
    recon: ReconOptions = field(default_factory=ReconOptions)
    track: track_step.TrackSettings = field(default_factory=track_step.TrackSettings)

    def __post_init__(self):
        voxel = self.recon.hull.voxel
        if voxel != "auto" and not (isinstance(voxel, float) and 0 < voxel < 10):
            raise CaptureError(f"recon.hull.voxel {voxel!r}: expected auto or metres, e.g. 0.01")


@dataclass(frozen=True)
class Execution:
    """How a run is carried out; none of it changes the results.

    Attributes:
        workers: local recon processes (``None``: one per core, ``1``: in this process).
        scheduler: address of an existing Dask scheduler, instead of local workers.
        force: accept a configuration that differs from OUT's, redoing what it changes.
        quiet: no progress bars.
    """

    workers: int | None = None
    scheduler: str | None = None
    force: bool = False
    quiet: bool = False

    def __post_init__(self):
        if self.workers is not None and self.workers < 1:
            raise CaptureError(f"--workers {self.workers}: must be at least 1")
        if self.workers is not None and self.scheduler is not None:
            raise CaptureError("give --workers or --scheduler, not both")


# ------------------------------------------------------------------------------ configuration
def read_config(path: Path, capture_root: Path, out: Path) -> RunConfig:
    """The configuration in TOML file ``path``; its paths must stay in the capture or OUT."""
    try:
        config = toml_config.from_dict(RunConfig, toml_config.read_toml(path))
        check_paths(config, capture_root, out)
    except CaptureError as exc:
        message = str(exc)
        raise CaptureError(
            message if message.startswith(str(path)) else f"{path}: {message}"
        ) from None
    return config


def check_paths(config: RunConfig, capture_root: Path, out: Path) -> None:
    """Refuse a path of ``config`` that leads outside both the capture and OUT."""
    roots = [Path(capture_root).resolve(), Path(out).resolve()]
    named = {
        "run.skeleton": (config.run.skeleton, roots[0]),
        "run.logs": (config.run.logs, roots[1]),
    }
    for key, (value, base) in named.items():
        path = (base / value).resolve()
        if not any(path == root or root in path.parents for root in roots):
            raise CaptureError(
                f"{key} = {value!r} leads outside the capture and the output directory"
            )


def config_dict(config: RunConfig) -> dict:
    return toml_config.to_dict(config)


def differences(earlier: dict, now: dict) -> list[str]:
    """Dotted keys whose values differ between two configuration dicts, results-wise."""
    flat_a, flat_b = _flatten(earlier), _flatten(now)
    keys = sorted(set(flat_a) | set(flat_b))
    return [k for k in keys if k not in NOT_COMPARED and flat_a.get(k, "-") != flat_b.get(k, "-")]


def _flatten(table: dict, prefix: str = "") -> dict:
    flat = {}
    for key, value in table.items():
        if isinstance(value, dict):
            flat |= _flatten(value, f"{prefix}{key}.")
        else:
            flat[f"{prefix}{key}"] = value
    return flat


# ---------------------------------------------------------------------------------- the run
@dataclass(frozen=True)
class Plan:
    """What a run does, checked before anything is written.

    Attributes:
        frames: the frame ids to reconstruct and track.
        redo_recon: OUT's meshes were made from another capture or recon configuration, so
            they are all deleted and made again.
    """

    capture_root: Path
    skeleton: Skeleton
    frames: list[str]
    redo_recon: bool


def run_pipeline(capture_root: Path, out: Path, config: RunConfig, how: Execution) -> str:
    """Reconstruct and track; returns the summary to print.

    Everything is checked before OUT is touched: a refused run changes nothing there.
    """
    capture_root, out = Path(capture_root).resolve(), Path(out).resolve()
    plan = make_plan(capture_root, out, config, how.force)
    if how.scheduler is not None:
        check_scheduler(how.scheduler)
    with locked(out):
        change = _checked_change(capture_root, out, config, how.force)  # OUT under the lock
        plan = dataclasses.replace(plan, redo_recon=change.recon)
        remove_temporaries(out)
        if plan.redo_recon:
            # Before config.toml changes: every mesh kept in OUT is one of config.toml's.
            shutil.rmtree(out / "meshes", ignore_errors=True)
        write_config(out, config)
        write_json(out / STATE, _read_state(out) | {"capture": str(capture_root)})
        with RunLog.open(out / config.run.logs) as log:
            log.line(f"mvcap run {capture_root} {out}")
            log.line(f"execution: {_execution(how)}")
            log.block("configuration:", toml_config.dumps(config_dict(config)))
            lines = [f"run          {out}"]
            lines += reconstruct(out, plan, config, how, log)
            lines += track(out, plan, config.track, how, log)
            lines.append(f"log          {log.path}")
            log.line("finished")
    return "\n".join(lines)


def _execution(how: Execution) -> str:
    if how.scheduler:
        return f"recon on the Dask scheduler {how.scheduler}"
    if how.workers == 1:
        return "recon in this process"
    return f"recon on a local Dask cluster of {how.workers or 'one worker per core'}"


def make_plan(capture_root: Path, out: Path, config: RunConfig, force: bool) -> Plan:
    """Check the capture, the frames, the skeleton and OUT (a configuration that differs from
    OUT's is refused without ``force``)."""
    capture = load_capture(capture_root)
    if not capture.has_masks:
        raise CaptureError(f"{capture_root}: no masks/: run `mvcap ingest {capture_root}` first")
    frames = select(capture.frames, config.run.frames)
    if frames[0] != capture.frames[0]:
        raise CaptureError(
            f"--frames {config.run.frames}: leaves out the capture's first frame "
            f"{capture.frames[0]}, which skeleton.json describes and tracking starts from"
        )
    skeleton = _skeleton(capture, capture_root / config.run.skeleton)
    change = _checked_change(capture_root, out, config, force)
    return Plan(capture_root, skeleton, frames, redo_recon=change.recon)


def _checked_change(capture_root: Path, out: Path, config: RunConfig, force: bool) -> Change:
    change = _changes(capture_root, out, config)
    if change.reason and not force:
        raise CaptureError(f"{out}: {change.reason}; use --force to redo what it changes")
    return change


def _skeleton(capture: Capture, path: Path) -> Skeleton:
    if path == capture.root / "skeleton.json" and capture.skeleton is not None:
        return capture.skeleton
    if not path.is_file():
        raise CaptureError(
            f"{path}: file not found (the tracker needs the skeleton at the first frame)"
        )
    return read_skeleton(path)


@dataclass(frozen=True)
class Change:
    """How OUT's earlier run differs from this one: ``reason`` in words (``""``: it does not),
    ``recon``: its meshes do not hold for this run's configuration."""

    reason: str = ""
    recon: bool = False


def _changes(capture_root: Path, out: Path, config: RunConfig) -> Change:
    if not out.exists():
        return Change()
    if not out.is_dir():
        raise CaptureError(f"{out}: exists and is not a directory")
    if not (out / CONFIG).is_file():
        others = sorted(
            p.name for p in out.iterdir() if p.name != LOCK and not _TEMPORARY.match(p.name)
        )
        if not others:
            return Change()
        return Change(f"holds {', '.join(others[:3])}, not written by `mvcap run`", recon=True)
    try:
        data = toml_config.read_toml(out / CONFIG)
        earlier = config_dict(toml_config.from_dict(RunConfig, data))
    except CaptureError as exc:
        return Change(f"its {CONFIG} cannot be used ({exc})", recon=True)
    capture = _read_state(out).get("capture")
    if capture is not None and capture != str(capture_root):
        return Change(f"was made from another capture, {capture}", recon=True)
    now = config_dict(config)
    keys = differences(earlier, now)
    if not keys:
        return Change()
    flat_a, flat_b = _flatten(earlier), _flatten(now)
    shown = ", ".join(f"{k} {flat_a.get(k, '-')!r} -> {flat_b.get(k, '-')!r}" for k in keys[:3])
    more = f" and {len(keys) - 3} more" if len(keys) > 3 else ""
    return Change(
        f"was made with another configuration ({shown}{more})",
        recon=any(k.startswith("recon.") for k in keys),
    )


@contextmanager
def locked(out: Path) -> Iterator[None]:
    """Hold OUT's lock file; a second run on the same OUT is refused while one writes there."""
    out.mkdir(parents=True, exist_ok=True)
    with open(out / LOCK, "a") as fh:
        try:
            fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise CaptureError(f"{out}: another `mvcap run` is writing here; wait for it") from None
        try:
            yield
        finally:
            fcntl.flock(fh, fcntl.LOCK_UN)


def remove_temporaries(out: Path) -> None:
    """Delete the temporary files and folders a killed run left in OUT and OUT/meshes."""
    for folder in (out, out / "meshes"):
        if not folder.is_dir():
            continue
        for path in folder.iterdir():
            if not _TEMPORARY.match(path.name):
                continue
            if path.is_dir() and not path.is_symlink():
                shutil.rmtree(path)
            else:
                path.unlink()


def write_config(out: Path, config: RunConfig) -> None:
    path = out / CONFIG
    tmp = path.with_name(f".{path.name}.tmp{os.getpid()}")
    tmp.write_text(toml_config.dumps(config_dict(config)), encoding="utf-8")
    os.replace(tmp, path)


def _read_state(out: Path) -> dict:
    path = out / STATE
    if not path.is_file():
        return {}
    try:
        state = read_json(path)
    except CaptureError:
        return {}
    return state if isinstance(state, dict) else {}


# ---------------------------------------------------------------------------------- the steps
def reconstruct(out: Path, plan: Plan, config: RunConfig, how: Execution, log: RunLog) -> list[str]:
    """The recon step: every frame of the plan not complete yet; returns its summary lines."""
    start = time.perf_counter()
    with tqdm(
        total=len(plan.frames), desc="recon", unit="frame", disable=how.quiet, file=sys.stderr
    ) as bar:

        def on_outcome(outcome: FrameOutcome) -> None:
            bar.update()
            log.frame("recon", outcome.frame, _describe(outcome))

        outcomes = reconstruct_frames(
            plan.capture_root,
            out,
            plan.frames,
            config.recon,
            workers=how.workers,
            scheduler=how.scheduler,
            on_outcome=on_outcome,
        )
    seconds = time.perf_counter() - start
    done = [o for o in outcomes if o.status == "done"]
    kept = [o for o in outcomes if o.status == "kept"]
    skipped = [o for o in outcomes if o.status == "skipped"]
    rate = f", {60 * len(done) / seconds:.1f} frames/min" if done else ""
    line = (
        f"recon        {len(outcomes)} frames: {len(done)} reconstructed, {len(kept)} kept "
        f"(complete before), {len(skipped)} skipped, {seconds:.1f} s{rate}"
    )
    log.line(line)
    first = outcomes[0]
    if first.status == "skipped":
        raise CaptureError(f"frame {first.frame}, which tracking starts from: {first.reason}")
    return [line, *(f"skipped      {o.frame}: {o.reason}" for o in skipped)]


def _describe(outcome: FrameOutcome) -> str:
    if outcome.status == "done":
        return f"done, {outcome.vertices} vertices, {outcome.seconds:.2f} s"
    if outcome.status == "kept":
        return "kept (complete before)"
    return f"skipped: {outcome.reason}"


def track(
    out: Path, plan: Plan, settings: track_step.TrackSettings, how: Execution, log: RunLog
) -> list[str]:
    """The tracking step, sequential, unless its inputs and outputs are those of an earlier run;
    returns its summary lines."""
    folder = out / "meshes"
    fingerprint = track_fingerprint(folder, plan, settings)
    if _read_state(out).get("track_inputs") == fingerprint and _track_outputs_valid(out, plan):
        line = f"track        kept {out / 'track.json'} (its inputs are unchanged)"
        log.line(line)
        return [line]
    model = track_step.model_from_mesh(
        plan.skeleton, track_step.read_mesh(folder / f"{plan.frames[0]}.ply")
    )
    tracker = Tracker(model, settings.options_for(model))
    bars = dict(disable=how.quiet, file=sys.stderr)
    with (
        tqdm(total=len(plan.frames), desc="track", unit="frame", **bars) as frames_bar,
        tqdm(desc="solver", unit="it", leave=False, **bars) as iterations_bar,
    ):
        tracker.on_fit = lambda result: iterations_bar.update(result.iterations)

        def on_frame(frame: str, result) -> None:
            frames_bar.update()
            log.line(track_step.progress_line(frame, result))

        track_step.track_frames(tracker, folder, plan.frames, on_frame)
    track_step.write_outputs(out, tracker, plan.frames, settings.fps)
    write_json(out / STATE, _read_state(out) | {"track_inputs": fingerprint})
    lines = track_step.summary(tracker, plan.frames, out).splitlines()
    for line in lines:
        log.line(line)
    return lines


def track_fingerprint(folder: Path, plan: Plan, settings: track_step.TrackSettings) -> str:
    """SHA-256 of everything the tracking step reads: settings, skeleton, frames, meshes."""
    digest = hashlib.sha256()
    header = {
        "settings": toml_config.to_dict(settings),
        "skeleton": skeleton_to_dict(plan.skeleton),
        "frames": plan.frames,
    }
    digest.update(json.dumps(header, sort_keys=True).encode())
    for frame in plan.frames:
        path = folder / f"{frame}.ply"
        digest.update(frame.encode())
        digest.update(_file_digest(path) if path.is_file() else b"missing")
    return digest.hexdigest()


def _file_digest(path: Path) -> bytes:
    digest = hashlib.sha256()
    with open(path, "rb") as fh:
        for chunk in iter(lambda: fh.read(1 << 20), b""):
            digest.update(chunk)
    return digest.digest()


def _track_outputs_valid(out: Path, plan: Plan) -> bool:
    try:
        frames = read_track(out / "track.json").frames
        read_ply(out / "model" / "model.ply")
    except (CaptureError, MeshFormatError, OSError):
        return False
    return frames == plan.frames and (out / "motion.bvh").is_file()
