"""MediaPipe's pose landmarker and its person segmentation, on RGB images.

MediaPipe 0.10.14 carries ``pose_landmark_full.tflite`` and ``pose_detection.tflite`` (the
landmarker, whose segmentation is used for masks) inside its wheel and runs them on the CPU,
offline. It is the optional ``pose`` extra: its wheel asks for the GUI build of OpenCV (which
would replace the headless one mvcap needs) and for jax (which its pose solution does not use),
so it is installed without its own dependencies (``make pose``, or the two pip commands of
:data:`INSTALL`); docs/skeleton.md says why.
"""

from __future__ import annotations

import contextlib
import os
import warnings

import numpy as np

from data_tools.errors import CaptureError

INSTALL = "pip install 'mvcap[pose]' && pip install --no-deps mediapipe==0.10.14 (or: make pose)"
N_LANDMARKS = 33


class DetectorMissing(CaptureError):
    """The pose detector is not installed (the message says what to install)."""


def require_mediapipe():
    """The ``mediapipe.solutions`` module, or a one-line error saying what to install."""
    os.environ.setdefault("GLOG_minloglevel", "2")  # MediaPipe's C++ start-up messages
    os.environ.setdefault("TF_CPP_MIN_LOG_LEVEL", "3")
    warnings.filterwarnings("ignore", "SymbolDatabase.GetPrototype", UserWarning)
    try:
        from mediapipe.python import solutions
    except ImportError as exc:
        raise DetectorMissing(f"MediaPipe is not installed ({exc.name}): {INSTALL}") from None
    return solutions


def mediapipe_available() -> bool:
    """Whether the ``pose`` extra is installed (for tests to skip with the reason)."""
    try:
        require_mediapipe()
    except CaptureError:
        return False
    return True


class _MediaPipePose:
    """MediaPipe Pose on single images (``static_image_mode``: no tracking between calls), a
    context manager that releases the graph.

    Each model TensorFlow Lite starts (the detector at the first call, the landmarker at the
    first person found) writes C++ notes (the XNNPACK delegate, absl's "before InitializeLog"
    warning, the feedback manager) to file descriptor 2 whatever GLOG_minloglevel says, some
    from the graph's own threads after a call has returned; they would stand around a
    command's one-line error. So that descriptor is silenced while the graph is open as a
    context manager (its users write nothing there meanwhile), else during each call."""

    def __init__(self, **options):
        solutions = require_mediapipe()
        self._pose = solutions.pose.Pose(
            static_image_mode=True, min_detection_confidence=0.3, **options
        )
        self._silenced = None

    def __enter__(self):
        self._silenced = _descriptor_2_silenced()
        self._silenced.__enter__()
        return self

    def __exit__(self, *exc):
        try:
            self._pose.close()
        finally:
            self._silenced.__exit__(None, None, None)
            self._silenced = None

    def _process(self, image: np.ndarray):
        """MediaPipe's result for an ``(H, W, 3) uint8`` RGB image."""
        with contextlib.nullcontext() if self._silenced else _descriptor_2_silenced():
            return self._pose.process(np.ascontiguousarray(image))


@contextlib.contextmanager
def _descriptor_2_silenced():
    """File descriptor 2 (C libraries' stderr) sent to the null device, then restored."""
    saved = os.dup(2)
    try:
        with open(os.devnull, "wb") as null:
            os.dup2(null.fileno(), 2)
        yield
    finally:
        os.dup2(saved, 2)
        os.close(saved)


class PoseDetector(_MediaPipePose):
    """MediaPipe Pose's 33 landmarks."""

    def __init__(self, complexity: int = 1):
        super().__init__(model_complexity=complexity)

    def detect(self, image: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Landmarks of the most prominent person in an ``(H, W, 3) uint8`` RGB image:
        ``uv (33, 2) float64`` pixels (NaN when nobody is found) and ``confidence (33,)``
        (the landmark's visibility, 0 when nobody is found)."""
        height, width = image.shape[:2]
        result = self._process(image)
        if result.pose_landmarks is None:
            return np.full((N_LANDMARKS, 2), np.nan), np.zeros(N_LANDMARKS)
        marks = result.pose_landmarks.landmark
        uv = np.array([[m.x * width - 0.5, m.y * height - 0.5] for m in marks])
        return uv, np.array([m.visibility for m in marks])

    def detect_any_way_up(self, image: np.ndarray) -> tuple[np.ndarray, np.ndarray, int]:
        """:meth:`detect`, and where nobody is found upright, the image turned by 90, 180 and
        270 degrees, the turn whose landmarks are the most confident kept (turned back to the
        image's pixels); also how many quarter turns that was (0: upright). The detector finds
        people by an upright face and torso; a body bent over, crouched or lying, or seen
        from behind, is often found turned (on a CMU crouch: nobody in 12 views upright, a
        person in 5 of them turned)."""
        uv, confidence = self.detect(image)
        if confidence.any():
            return uv, confidence, 0
        kept = 0
        for turns in (1, 2, 3):
            turned_uv, turned_confidence = self.detect(np.ascontiguousarray(np.rot90(image, turns)))
            if turned_confidence.sum() > confidence.sum():
                uv, confidence, kept = turned_uv, turned_confidence, turns
        return (uv if kept == 0 else unturned(uv, kept, image.shape[:2])), confidence, kept


def unturned(uv: np.ndarray, turns: int, shape: tuple[int, int]) -> np.ndarray:
    """``(N, 2)`` pixels (centres at integers) of ``np.rot90(image, turns)`` as pixels of
    ``image`` of ``shape`` ``(H, W)``: each quarter turn back maps ``(x, y)`` to
    ``(h - 1 - y, x)``, ``h`` the height of the image turned that far."""
    uv = np.asarray(uv, dtype=np.float64)
    for level in range(turns, 0, -1):
        height = shape[1] if level % 2 else shape[0]
        uv = np.stack([height - 1 - uv[:, 1], uv[:, 0]], axis=1)
    return uv


class PersonSegmenter(_MediaPipePose):
    """MediaPipe Pose's segmentation: the most prominent person's silhouette, a probability
    per pixel. Chosen over MediaPipe's selfie segmentation, which is made for a face near the
    camera: on the Pose2Sim demo's frame 50 it also took parts of the room and the people in
    the background, where the pose model's mask held the subject alone (docs/skeleton.md)."""

    def __init__(self):
        super().__init__(enable_segmentation=True)

    def probability(self, image: np.ndarray) -> np.ndarray:
        """``(H, W) float32`` in [0, 1] for an ``(H, W, 3) uint8`` RGB image (all 0 where
        nobody is found)."""
        result = self._process(image)
        if result.segmentation_mask is None:
            return np.zeros(image.shape[:2], np.float32)
        return np.asarray(result.segmentation_mask, dtype=np.float32)
