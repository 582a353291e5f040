"""A frame's stored detections in a capture's cameras, and their triangulation with each view's
left and right resolved against the others (the skeleton's start, the tracker's markers and
the triangulation peer of ``python -m bench keypoints_baseline`` all read them here)."""

from __future__ import annotations

import numpy as np

from data_tools.capture.load import Capture
from data_tools.detect.landmarks import MIRROR
from data_tools.errors import CaptureError
from data_tools.files.keypoints import keypoints_path, read_keypoints
from recon.triangulation import Triangulated, TriangulationOptions, triangulate


def stored_landmarks(
    capture: Capture, frame: str
) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """``(V, L, 2)`` pixels, ``(V, L)`` confidences and ``(V,)`` quarter turns (the image the
    person was found in) of the capture's cameras at ``frame`` from CAPTURE/keypoints/;
    ``None`` where a camera has no entry (the keypoint step has not seen it) or the file is
    broken."""
    path = keypoints_path(capture.root, frame)
    if not path.is_file():
        return None
    try:
        cameras = read_keypoints(path)
    except CaptureError:
        return None
    if any(name not in cameras for name in capture.camera_names):
        return None
    found = [cameras[name] for name in capture.camera_names]
    if len({len(f.confidence) for f in found}) != 1:
        return None
    turns = np.array([f.turns for f in found])
    return np.stack([f.uv for f in found]), np.stack([f.confidence for f in found]), turns


def resolved_landmarks(
    capture: Capture,
    frame: str,
    options: TriangulationOptions | None = None,
    masks: list[np.ndarray] | None = None,
) -> tuple[np.ndarray, np.ndarray, Triangulated] | None:
    """The stored landmarks of ``frame`` with each view's left and right resolved against the
    others, ``(V, L, 2)`` pixels and ``(V, L)`` confidences, and their triangulation
    (confidence-weighted, robust, silhouettes ``masks`` voting where given:
    :func:`recon.triangulation.triangulate`); ``None`` where they are not stored."""
    found = stored_landmarks(capture, frame)
    if found is None:
        return None
    uv, confidence, _ = found
    options = options or TriangulationOptions()
    result = triangulate(list(capture.cameras), uv, confidence, options, MIRROR, masks)
    uv = np.where(result.swapped[:, None, None], uv[:, MIRROR], uv)
    confidence = np.where(result.swapped[:, None], confidence[:, MIRROR], confidence)
    return uv, confidence, result
