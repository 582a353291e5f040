"""What a run does, checked before anything is written: the capture, the cameras it uses,
the frames and the skeleton."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from data_tools.capture.load import Capture, load_capture
from data_tools.capture.selection import select
from data_tools.errors import CaptureError
from data_tools.files.jsonio import read_json
from data_tools.files.skeleton import read_skeleton
from data_tools.pipeline.config import RunConfig
from data_tools.skeleton.inputs import FIT_RECORD, skeleton_digest
from tracking.skeleton import Skeleton


@dataclass(frozen=True)
class Plan:
    """What a run does, checked before anything is written.

    Attributes:
        capture: the loaded capture; ``used``: it without the cameras held out.
        skeleton: its skeleton at the first frame; ``on_joints``: its joints are the pose
            detector's keypoints (:func:`keypoint_joints`).
        frames: the frame ids to reconstruct and track.
    """

    capture: Capture
    used: Capture
    skeleton: Skeleton
    frames: list[str]
    on_joints: bool = False


def make_plan(capture_root: Path, config: RunConfig) -> Plan:
    """Check the capture, the frames and the skeleton."""
    capture = capture_with_masks(capture_root)
    frames = select(capture.frames, config.run.frames, "frames")
    if frames[0] != capture.frames[0]:
        raise CaptureError(
            f"frames {config.run.frames}: leaves out the capture's first frame "
            f"{capture.frames[0]}, which skeleton.json describes and tracking starts from"
        )
    skeleton = _skeleton(capture, capture_root / config.run.skeleton)
    used = capture.without(config.cameras.exclude)
    return Plan(capture, used, skeleton, frames, keypoint_joints(capture, skeleton))


def keypoint_joints(capture: Capture, skeleton: Skeleton) -> bool:
    """Whether ``skeleton``'s joints are the pose detector's keypoints: the one `mvcap
    skeleton` wrote into the capture (its record's digest) on a hull too loose to fit it to."""
    path = capture.root / FIT_RECORD
    try:
        record = read_json(path) if path.is_file() else {}
    except CaptureError:
        return False
    if not isinstance(record, dict) or record.get("joints") != "keypoints":
        return False
    return record.get("skeleton") == skeleton_digest(skeleton)


def capture_with_masks(capture_root: Path) -> Capture:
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
