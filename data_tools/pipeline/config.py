"""The configuration of a run: every parameter, as OUT/config.toml and ``--config`` hold it."""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path

from checks.files import inside
from data_tools.capture.selection import CameraSelection, parse_slice
from data_tools.errors import CaptureError
from data_tools.files import toml
from data_tools.reconstruction.options import ReconOptions
from data_tools.track.settings import TrackSettings


@dataclass(frozen=True)
class RunOptions:
    """The ``[run]`` table.

    Attributes:
        frames: the capture's frames by number, ``A:B[:S]`` or ``N``
            (:func:`~data_tools.capture.selection.select`; ``None``: all); it must keep the
            first frame, which skeleton.json describes and the tracker starts from.
        skeleton: the skeleton file, relative to the capture (default ``skeleton.json``), which
            it must stay inside with links followed, or an absolute path.
        logs: the folder of the run logs, relative to OUT (default ``logs``), inside the
            capture or OUT.
    """

    frames: str | None = None
    skeleton: str = "skeleton.json"
    logs: str = "logs"

    def __post_init__(self):
        if self.frames is not None:
            parse_slice(self.frames, "frames")


@dataclass(frozen=True)
class RunConfig:
    """Every parameter of a run: ``[run]``, ``[cameras]`` (:class:`CameraSelection`),
    ``[recon]`` (:class:`ReconOptions`) and ``[track]`` (:class:`TrackSettings`)."""

    run: RunOptions = field(default_factory=RunOptions)
    cameras: CameraSelection = field(default_factory=CameraSelection)
    recon: ReconOptions = field(default_factory=ReconOptions)
    track: TrackSettings = field(default_factory=TrackSettings)


@dataclass(frozen=True)
class Execution:
    """How a step is carried out; none of it changes the results.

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

    def describe(self) -> str:
        if self.scheduler:
            return f"recon on the Dask scheduler {self.scheduler}"
        if self.workers == 1:
            return "recon in this process"
        return f"recon on a local Dask cluster of {self.workers or 'one worker per core'}"


def read_config(path: Path, capture_root: Path, out: Path) -> RunConfig:
    """The configuration in TOML file ``path``; its paths must stay in the capture or OUT."""
    try:
        config = toml.from_dict(RunConfig, toml.read_toml(path))
        check_paths(config, capture_root, out)
    except CaptureError as exc:
        message = str(exc)
        raise CaptureError(
            message if message.startswith(str(path)) else f"{path}: {message}"
        ) from None
    return config


def check_paths(config: RunConfig, capture_root: Path, out: Path) -> None:
    """Refuse a path of ``config`` that leads where it may not: the skeleton, an input, as
    every input named relative to a folder (:func:`checks.files.inside`: a relative path stays
    inside the capture with links followed, an absolute one is the user's); the logs folder,
    an output, written as it is named (``..`` removed), inside the capture or OUT."""
    skeleton = config.run.skeleton
    inside(capture_root, skeleton, CaptureError, f"run.skeleton = {skeleton!r}")
    roots = [Path(os.path.abspath(capture_root)), Path(os.path.abspath(out))]
    logs = Path(os.path.normpath(roots[1] / config.run.logs))
    if not any(logs == root or root in logs.parents for root in roots):
        raise CaptureError(
            f"run.logs = {config.run.logs!r} leads outside the capture and the output directory"
        )
