"""The skeleton from a 2D pose detector: MediaPipe's landmarks in every view, triangulated
robustly (:mod:`recon.triangulation`: RANSAC over views, confidence weights, distortion, a
left/right mirror per view), then mapped onto mvcap's human joints
(:mod:`data_tools.detect.landmarks`)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from data_tools.detect.landmarks import MIRROR, joint_weights, joints_from_landmarks
from data_tools.detect.mediapipe_models import PoseDetector
from data_tools.errors import CaptureError
from recon.camera import Camera
from recon.triangulation import Triangulated, TriangulationOptions, triangulate
from tracking.human import NAMES, PARENTS, human_template
from tracking.skeleton import Skeleton


@dataclass(frozen=True, eq=False)
class Detections:
    """Attributes: ``uv (V, 33, 2)`` pixels (NaN: not found), ``confidence (V, 33)``,
    ``turns (V,)`` the quarter turns of the image the person was found in (0: upright)."""

    uv: np.ndarray
    confidence: np.ndarray
    turns: np.ndarray


def detect_views(images: list[np.ndarray]) -> Detections:
    """MediaPipe Pose in each ``(H, W, 3) uint8`` RGB image, any way up."""
    with PoseDetector() as detector:
        found = [detector.detect_any_way_up(image) for image in images]
    uv, confidence, turns = zip(*found)
    return Detections(np.stack(uv), np.stack(confidence), np.array(turns))


def keypoint_skeleton(
    cameras: list[Camera],
    detections: Detections,
    options: TriangulationOptions | None = None,
    template: Skeleton | None = None,
    masks: list[np.ndarray] | None = None,
) -> tuple[Skeleton, Triangulated]:
    """The human skeleton (metres) from ``detections`` in the views of ``cameras`` (with their
    ``(H, W) bool`` silhouettes ``masks``, which a landmark must lie inside), and the
    triangulation it came from; the joints no landmark marks (pelvis, chest, neck, and a lost
    leaf) are put where ``template`` (mvcap's 16 human joints; default: mvcap's human) has
    them relative to the others."""
    options = options or TriangulationOptions()
    template = template or human_template()[0]
    found = (detections.confidence >= options.min_confidence).sum(axis=1)
    if (found > 0).sum() < 2:
        raise CaptureError(
            f"the pose detector found a person in {(found > 0).sum()} of {len(cameras)} views; "
            "the keypoints method needs two (try --method hull)"
        )
    result = triangulate(cameras, detections.uv, detections.confidence, options, MIRROR, masks)
    joints = joints_from_landmarks(result.points, joint_weights(template))
    joints = _leaves_filled(joints, template.positions)
    lost = [NAMES[j] for j in np.flatnonzero(~np.isfinite(joints).all(axis=1))]
    if lost:
        raise CaptureError(
            f"no two views agree on the {', '.join(lost)}: the keypoints method cannot place "
            "them (try --method hull)"
        )
    return Skeleton(NAMES, _parents(), joints), result


def _parents() -> list[int]:
    return [-1 if PARENTS[n] is None else NAMES.index(PARENTS[n]) for n in NAMES]


def _leaves_filled(joints: np.ndarray, rest: np.ndarray) -> np.ndarray:
    """``(16, 3)`` with a lost hand, ankle or head put where the template (joints ``rest``)
    has it: its bone continues the parent's bone, with the template's length ratio to it (a
    small, fast hand is the landmark detectors lose first; the arm check of
    :func:`data_tools.skeleton.arm_check.refit_arms` then looks for it on the hull)."""
    parents = _parents()
    joints = joints.copy()
    for j in range(len(NAMES)):
        p = parents[j]
        if j in parents or p < 0 or np.isfinite(joints[j]).all() or parents[p] < 0:
            continue
        g = parents[p]
        bone = joints[p] - joints[g]
        ratio = np.linalg.norm(rest[j] - rest[p]) / np.linalg.norm(rest[p] - rest[g])
        joints[j] = joints[p] + ratio * bone
    return joints
