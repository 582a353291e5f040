"""`mvcap keypoints`: MediaPipe Pose in every camera's image of each frame, any way up, into
CAPTURE/keypoints/<frame>.json; a camera's entry is kept while its image is the one it was
detected in (the image file's digest), whichever detector made it, so a rerun detects only
what changed."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from data_tools.capture.load import Capture
from data_tools.errors import CaptureError
from data_tools.files.digest import file_digest
from data_tools.files.keypoints import Detected, keypoints_path, read_keypoints, write_keypoints


def detector_name() -> str:
    """The detector and its version, as the files record it."""
    from importlib.metadata import version

    return f"mediapipe-pose-{version('mediapipe')}-full, any way up"


@dataclass(frozen=True)
class KeypointOutcome:
    """``detected``: frames with at least one camera detected again; ``kept``: frames whose
    entries all held; ``empty``: ``(frame, camera)`` where nobody was found."""

    detected: list[str]
    kept: list[str]
    empty: list[tuple[str, str]]


def detect_keypoints(
    capture: Capture,
    frames: list[str],
    force: bool = False,
    on_frame: Callable[[str], None] = lambda frame: None,
) -> KeypointOutcome:
    """Detect the landmarks of ``frames`` in every camera of ``capture`` where the stored
    ones do not hold (all of them with ``force``); the detector (the ``pose`` extra) is only
    needed where something is to be detected."""
    detected, kept, empty = [], [], []
    with _Detector() as detector:
        for frame in frames:
            path = keypoints_path(capture.root, frame)
            earlier = {} if force else _earlier(path)
            cameras, fresh = {}, False
            for camera in capture.camera_names:
                digest = file_digest(capture.image_paths[camera][frame])
                found = earlier.get(camera)
                if found is None or found.image != digest:
                    found, fresh = detector.detect(capture.image(camera, frame), digest), True
                cameras[camera] = found
                if not found.confidence.any():
                    empty.append((frame, camera))
            if fresh:
                write_keypoints(path, earlier | cameras)
            (detected if fresh else kept).append(frame)
            on_frame(frame)
    return KeypointOutcome(detected, kept, empty)


class _Detector:
    """MediaPipe Pose, opened at its first use and closed with the block."""

    def __init__(self):
        self._pose, self._name = None, ""

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        if self._pose is not None:
            self._pose.__exit__(*exc)

    def detect(self, image, digest: str) -> Detected:
        if self._pose is None:
            from data_tools.detect.mediapipe_models import PoseDetector

            self._pose, self._name = PoseDetector().__enter__(), detector_name()
        uv, confidence, turns = self._pose.detect_any_way_up(image)
        return Detected(uv, confidence, turns, digest, self._name)


def _earlier(path) -> dict[str, Detected]:
    """The entries of an earlier file (none when it is missing or broken)."""
    if not path.is_file():
        return {}
    try:
        return read_keypoints(path)
    except CaptureError:
        return {}
