"""The paper's comparison: the four trackers run on the same meshes (the surface alone: no
keypoints, which are no part of the paper's method), each into
OUT/methods/<name>/ (track.json, motion.bvh, model/, as the tracking step writes them, and
provenance.json: the fingerprint of what it tracked and the digests of those files).

A method's folder is built beside it and swapped in once complete, and it is reused only while
its provenance holds: the same meshes, skeleton, frames and settings, and its files unchanged.
The ground truth is no input of these folders: eval scores them against it afresh every run.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

from data_tools.capture.load import load_capture
from data_tools.errors import CaptureError
from data_tools.files.atomic import remove_temporaries, replaced_folder
from data_tools.files.jsonio import write_json
from data_tools.files.schema import Provenance, read_validated
from data_tools.pipeline.track_step import outputs_hold, track_fingerprint
from data_tools.reconstruction.files import MESHES
from data_tools.track.observations import required_skeleton, tracked_frames
from data_tools.track.outputs import output_digests, write_outputs
from data_tools.track.sequence import track_sequence
from data_tools.track.settings import TrackSettings
from data_tools.track.summary import track_summary
from tracking.terms.keypoints import KeypointOptions
from tracking.tracker import METHODS, TrackOptions

METHODS_FOLDER = "methods"
PROVENANCE = "provenance.json"


def parse_methods(text: str | None) -> list[str]:
    """``"icp,full"`` to ``["icp", "full"]``, checked against the tracker's methods."""
    if not text:
        return []
    names = [name.strip() for name in text.split(",") if name.strip()]
    unknown = [name for name in names if name not in METHODS]
    if unknown or not names:
        raise CaptureError(f"--methods {text!r}: expected some of {','.join(METHODS)}")
    return list(dict.fromkeys(names))


def run_methods(
    capture_root: Path,
    out: Path,
    methods: list[str],
    force: bool,
    say: Callable[[str], None] = print,
) -> None:
    """Track OUT/meshes with each method (default settings otherwise) into
    OUT/methods/<name>/; a method whose folder was made from these inputs is kept unless
    ``force``."""
    capture = load_capture(capture_root)
    skeleton = required_skeleton(capture)
    folder = Path(out) / MESHES
    frames = tracked_frames(folder, capture.frames)
    remove_temporaries(Path(out) / METHODS_FOLDER)
    for name in methods:
        target = Path(out) / METHODS_FOLDER / name
        options = TrackOptions(method=name, keypoints=KeypointOptions(weight=0.0))
        settings = TrackSettings(tracker=options)
        fps = settings.frame_rate(capture.fps)
        fingerprint = track_fingerprint(folder, skeleton, frames, settings, fps, {})
        if not force and _current(target, frames, fingerprint):
            say(f"eval: method {name}: reusing {target / 'track.json'} (same inputs)")
            continue
        tracker = track_sequence(skeleton, folder, frames, settings)
        with replaced_folder(target, force=True) as tmp:
            write_outputs(tmp, tracker, frames, settings, fps, folder)
            record = {"inputs": fingerprint, "outputs": output_digests(tmp)}
            write_json(tmp / PROVENANCE, record)
        say(f"eval: method {name}: {track_summary(tracker, frames, target).splitlines()[0]}")


def _current(target: Path, frames: list[str], fingerprint: str) -> bool:
    """Whether ``target`` was made from the inputs ``fingerprint`` describes, its files as
    they were written."""
    if not (target / PROVENANCE).is_file():
        return False
    try:
        record = read_validated(Provenance, target / PROVENANCE, "a provenance record")
    except CaptureError:
        return False
    return record.inputs == fingerprint and outputs_hold(target, frames, record.outputs)
