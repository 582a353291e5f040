"""The tracking step: OUT's meshes tracked into OUT/track.json, the motion files and model/,
redone only when what it reads changed (the fingerprint of its inputs in OUT/run.json) or its
outputs are not the files it wrote (their digests, also in run.json)."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

from data_tools.errors import CaptureError
from data_tools.files import toml
from data_tools.files.digest import file_digest, value_digest
from data_tools.files.skeleton import skeleton_to_dict
from data_tools.files.track import read_track
from data_tools.pipeline.derived import made_from_meshes, removal_note, track_replaced
from data_tools.pipeline.record import read_state, update_state, write_tables
from data_tools.reconstruction.files import MESHES
from data_tools.track.keypoints import KeypointSource
from data_tools.track.outputs import output_digests, write_outputs
from data_tools.track.sequence import track_sequence
from data_tools.track.settings import TrackSettings
from data_tools.track.summary import track_summary
from tracking.skeleton import Skeleton
from tracking.solver import FitResult
from tracking.tracker import TrackedFrame


def track_step(
    out: Path,
    skeleton: Skeleton,
    folder: Path,
    frames: list[str],
    settings: TrackSettings,
    fps: float,
    fingerprint: str,
    keypoints: KeypointSource,
    on_frame: Callable[[str, TrackedFrame], None] = lambda frame, result: None,
    on_fit: Callable[[FitResult], None] = lambda result: None,
) -> list[str]:
    """Track ``folder``'s meshes of ``frames``, and the ``keypoints`` where there are any, into
    OUT; returns the summary lines.

    ``fps``: frame numbers per second of the outputs (``settings.frame_rate`` of the capture's).
    ``fingerprint`` (:func:`track_fingerprint` of these inputs) is recorded once the outputs
    are complete. OUT must be locked by the caller.
    """
    seen, why = keypoints.load()
    tracker = track_sequence(skeleton, folder, frames, settings, on_frame, on_fit, seen)
    update_state(out, track_inputs=None, track_outputs=None)
    removed = track_replaced(out)
    write_tables(out, {"track": toml.to_dict(settings)})
    write_outputs(out, tracker, frames, settings, fps, folder, seen)
    update_state(out, track_inputs=fingerprint, track_outputs=output_digests(out))
    if Path(folder).resolve() == (Path(out) / MESHES).resolve():
        made_from_meshes(out)
    lines = track_summary(tracker, frames, out, seen, why).splitlines()
    return lines + ([f"outputs      {removal_note(removed, 'a track')}"] if removed else [])


def track_fingerprint(
    folder: Path,
    skeleton: Skeleton,
    frames: list[str],
    settings: TrackSettings,
    fps: float,
    keypoints: dict,
) -> str:
    """SHA-256 of everything the tracking step reads: settings, frame rate, skeleton, frames,
    meshes, keypoints (:attr:`KeypointSource.record`)."""
    meshes = {
        frame: file_digest(path) if path.is_file() else "missing"
        for frame in frames
        for path in [Path(folder) / f"{frame}.ply"]
    }
    header = {
        "settings": toml.to_dict(settings),
        "fps": fps,
        "skeleton": skeleton_to_dict(skeleton),
        "frames": frames,
        "keypoints": keypoints,
    }
    return value_digest({**header, "meshes": meshes})


def is_current(out: Path, frames: list[str], fingerprint: str) -> bool:
    """Whether OUT's tracking outputs were made from the inputs ``fingerprint`` describes and
    are the files that step wrote (their digests in run.json), covering ``frames``."""
    state = read_state(out)
    if state.get("track_inputs") != fingerprint:
        return False
    return outputs_hold(out, frames, state.get("track_outputs"))


def outputs_hold(folder: Path, frames: list[str], recorded: dict | None) -> bool:
    """Whether the tracking outputs in ``folder`` are those whose digests were ``recorded``
    and their track.json covers ``frames``."""
    if not recorded or output_digests(folder) != recorded:
        return False
    try:
        return read_track(Path(folder) / "track.json").frames == frames
    except CaptureError:
        return False
