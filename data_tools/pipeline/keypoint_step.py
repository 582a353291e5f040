"""The keypoint step of a run (2D detections into CAPTURE/keypoints/, for the tracker) and what
a run says about the cameras it holds out."""

from __future__ import annotations

import sys
from collections.abc import Callable

from tqdm import tqdm

from data_tools.capture.load import Capture
from data_tools.capture.selection import CameraSelection
from data_tools.errors import CaptureError
from data_tools.files.jsonio import read_json
from data_tools.files.keypoints import keypoints_path
from data_tools.keypoints.step import detect_keypoints
from data_tools.skeleton.write import FIT_RECORD
from data_tools.track.keypoints import TRACKED
from data_tools.track.settings import TrackSettings
from tracking.skeleton import Skeleton


def held_out(capture: Capture, used: Capture) -> tuple[str, ...]:
    """The cameras of ``capture`` that ``used`` leaves out."""
    return tuple(name for name in capture.camera_names if name not in used.camera_names)


def held_out_lines(capture: Capture, cameras: CameraSelection) -> list[str]:
    """What a run holding ``cameras.exclude`` out says: that they are held out, and whether
    skeleton.json was fitted without them (else a score in them is flattered)."""
    if not cameras.exclude:
        return []
    names = ", ".join(cameras.exclude)
    lines = [f"held out     {names}: not used by the reconstruction or the tracker"]
    path = capture.root / FIT_RECORD
    try:
        fitted = read_json(path).get("cameras", []) if path.is_file() else []
    except CaptureError:
        fitted = []
    seen = [name for name in cameras.exclude if name in fitted]
    if seen:
        lines.append(
            f"warning      skeleton.json was fitted with {', '.join(seen)}: for a score in a "
            f"camera held out of everything, fit it without (mvcap skeleton {capture.root} "
            f"--exclude {','.join(cameras.exclude)} --force)"
        )
    return lines


def keypoint_step(
    capture: Capture,
    skeleton: Skeleton,
    frames: list[str],
    settings: TrackSettings,
    quiet: bool,
    log: Callable[[str], None],
) -> list[str]:
    """Detect the keypoints of ``frames`` in every camera of ``capture`` (held-out ones too:
    `mvcap eval --keypoints` scores the track in them) where they are not stored yet, for a
    ``skeleton`` with the joints a detector marks; returns the summary lines."""
    from data_tools.detect.mediapipe_models import INSTALL, mediapipe_available

    if settings.tracker.keypoints.weight == 0:
        return _said(log, "keypoints    not used (keypoints.weight 0)")
    if any(name not in skeleton.names for name in TRACKED):
        return _said(log, "keypoints    not used: the skeleton is not mvcap's human")
    if not mediapipe_available():
        stored = sum(keypoints_path(capture.root, f).is_file() for f in frames)
        return _said(
            log,
            f"keypoints    not detected: MediaPipe is not installed ({INSTALL}); the tracker "
            f"uses the {stored} of {len(frames)} frames stored in {capture.root / 'keypoints'}",
        )
    with tqdm(
        total=len(frames), desc="keypoints", unit="frame", disable=quiet, file=sys.stderr
    ) as bar:
        outcome = detect_keypoints(capture, frames, on_frame=lambda frame: bar.update())
    line = (
        f"keypoints    {len(frames)} frames: {len(outcome.detected)} detected, "
        f"{len(outcome.kept)} kept (same images)"
    )
    lines = [line]
    if outcome.empty:
        shown = ", ".join(f"{cam} at {frame}" for frame, cam in outcome.empty[:6])
        more = f" and {len(outcome.empty) - 6} more" if len(outcome.empty) > 6 else ""
        lines.append(
            f"keypoints    nobody found in {len(outcome.empty)} views ({shown}{more}): "
            "those views hold no keypoints for the tracker"
        )
    for text in lines:
        log(text)
    return lines


def _said(log: Callable[[str], None], line: str) -> list[str]:
    log(line)
    return [line]
