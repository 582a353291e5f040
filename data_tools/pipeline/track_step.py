"""The tracking step: OUT's meshes tracked into OUT/track.json, motion.bvh and model/, redone
only when what it reads changed (the fingerprint of its inputs in OUT/run.json)."""

from __future__ import annotations

import hashlib
import json
from collections.abc import Callable
from pathlib import Path

from data_tools.errors import CaptureError
from data_tools.files import toml
from data_tools.files.skeleton import skeleton_to_dict
from data_tools.files.track import read_track
from data_tools.pipeline.record import read_state, update_state, write_tables
from data_tools.track.outputs import OUTPUTS, write_outputs
from data_tools.track.sequence import track_sequence
from data_tools.track.settings import TrackSettings
from data_tools.track.summary import track_summary
from recon.mesh_io import MeshFormatError, read_ply
from tracking.skeleton import Skeleton
from tracking.solver import FitResult
from tracking.tracker import TrackedFrame

MOTION_FILES = [name for name in OUTPUTS if name.startswith(("motion.", "joints."))]


def track_step(
    out: Path,
    skeleton: Skeleton,
    folder: Path,
    frames: list[str],
    settings: TrackSettings,
    fps: float,
    fingerprint: str,
    on_frame: Callable[[str, TrackedFrame], None] = lambda frame, result: None,
    on_fit: Callable[[FitResult], None] = lambda result: None,
) -> list[str]:
    """Track ``folder``'s meshes of ``frames`` into OUT; returns the summary lines.

    ``fps``: frame numbers per second of the outputs (``settings.frame_rate`` of the capture's).
    ``fingerprint`` (:func:`track_fingerprint` of these inputs) is recorded once the outputs
    are complete. OUT must be locked by the caller.
    """
    tracker = track_sequence(skeleton, folder, frames, settings, on_frame, on_fit)
    update_state(out, track_inputs=None)
    write_tables(out, {"track": toml.to_dict(settings)})
    write_outputs(out, tracker, frames, settings, fps, folder)
    update_state(out, track_inputs=fingerprint)
    return track_summary(tracker, frames, out).splitlines()


def track_fingerprint(
    folder: Path, skeleton: Skeleton, frames: list[str], settings: TrackSettings, fps: float
) -> str:
    """SHA-256 of everything the tracking step reads: settings, frame rate, skeleton, frames,
    meshes."""
    digest = hashlib.sha256()
    header = {
        "settings": toml.to_dict(settings),
        "fps": fps,
        "skeleton": skeleton_to_dict(skeleton),
        "frames": frames,
    }
    digest.update(json.dumps(header, sort_keys=True).encode())
    for frame in frames:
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


def is_current(out: Path, frames: list[str], fingerprint: str) -> bool:
    """Whether OUT's tracking outputs were made from the inputs ``fingerprint`` describes and
    are whole: track.json covers ``frames``, model/ and motion.bvh are readable."""
    if read_state(out).get("track_inputs") != fingerprint:
        return False
    try:
        tracked = read_track(out / "track.json").frames
        read_ply(out / "model" / "model.ply")
    except (CaptureError, MeshFormatError, OSError):
        return False
    return tracked == frames and all((out / name).is_file() for name in MOTION_FILES)
