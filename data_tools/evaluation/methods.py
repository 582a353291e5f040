"""The paper's comparison: the four trackers run on the same meshes, each into
OUT/methods/<name>/ (track.json, motion.bvh, model/, as the tracking step writes them)."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

from data_tools.capture.load import load_capture
from data_tools.errors import CaptureError
from data_tools.reconstruction.files import MESHES
from data_tools.track.observations import required_skeleton, tracked_frames
from data_tools.track.outputs import write_outputs
from data_tools.track.sequence import track_sequence
from data_tools.track.settings import TrackSettings
from data_tools.track.summary import track_summary
from tracking.tracker import METHODS, TrackOptions

METHODS_FOLDER = "methods"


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
    OUT/methods/<name>/; a method whose track.json exists is kept unless ``force``."""
    capture = load_capture(capture_root)
    skeleton = required_skeleton(capture)
    folder = Path(out) / MESHES
    frames = tracked_frames(folder, capture.frames)
    for name in methods:
        target = Path(out) / METHODS_FOLDER / name
        if (target / "track.json").is_file() and not force:
            say(f"eval: method {name}: reusing {target / 'track.json'}")
            continue
        settings = TrackSettings(tracker=TrackOptions(method=name))
        tracker = track_sequence(skeleton, folder, frames, settings)
        write_outputs(target, tracker, frames, settings, capture.fps, folder)
        say(f"eval: method {name}: {track_summary(tracker, frames, target).splitlines()[0]}")
