"""The skeleton from a 2D pose detector: MediaPipe's landmarks in every view (the keypoint
step's, CAPTURE/keypoints/), triangulated robustly (:mod:`recon.triangulation`: RANSAC over
views, confidence weights, distortion, a left/right mirror per view), then mapped onto mvcap's
human joints (:mod:`data_tools.detect.landmarks`); where few cameras see the subject, each
bone as long as the keypoints make it over several frames (:func:`lengths_over_frames`), and
where many do, the hands and ankles (:func:`extremities_over_frames`)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from data_tools.capture.load import Capture
from data_tools.detect.landmarks import MIRROR, joint_weights, joints_from_landmarks
from data_tools.errors import CaptureError
from data_tools.keypoints.step import detect_keypoints
from data_tools.keypoints.views import resolved_landmarks, stored_landmarks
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


def stored_detections(capture: Capture, frames: list[str]) -> Detections:
    """The landmarks the keypoint step stored for the first of ``frames`` in the capture's
    cameras, detected first where they are not stored for any of ``frames``
    (:func:`data_tools.keypoints.step.detect_keypoints`; the tracker reads them later)."""
    detect_keypoints(capture, frames)
    found = stored_landmarks(capture, frames[0])
    if found is None:
        raise CaptureError(f"frame {frames[0]}: no stored keypoints for every camera")
    return Detections(*found)


def lengths_over_frames(
    skeleton: Skeleton, capture: Capture, frames: list[str], template: Skeleton
) -> tuple[Skeleton, dict]:
    """``skeleton`` with each bone as long as the median of its lengths in the keypoints
    triangulated at ``frames`` (its direction kept), and per bone the frames that measured it
    and their spread (metres, median absolute deviation). One frame's triangulation from few
    views is a few centimetres off per joint; the bones of a body do not change."""
    weights = joint_weights(template)
    measured = []
    for frame in frames:
        found = resolved_landmarks(capture, frame)
        if found is not None:
            joints = joints_from_landmarks(found[2].points, weights)
            bones = skeleton.bones
            measured.append(np.linalg.norm(joints[bones[:, 1]] - joints[bones[:, 0]], axis=1))
    lengths = np.array(measured).reshape(-1, len(skeleton.bones))
    seen = np.isfinite(lengths)
    median = np.array(
        [
            np.median(c[f]) if f.any() else own
            for c, f, own in zip(lengths.T, seen.T, skeleton.lengths)
        ]
    )
    spread = [
        float(np.median(np.abs(c[f] - m))) if f.any() else None
        for c, f, m in zip(lengths.T, seen.T, median)
    ]
    record = {
        name: {"frames": int(f.sum()), "spread_m": None if d is None else round(d, 4)}
        for name, f, d in zip(skeleton.bone_names, seen.T, spread)
    }
    return skeleton.with_lengths(median), record


# Bones whose body goes on past their joint (a hand past the palm's centre, a foot below the
# ankle): a capsule fitted to the hull or the rims reaches to the fingertips or the sole, and
# only the detector knows where the joint is.
EXTREMITIES = ("l_hand", "r_hand", "l_ankle", "r_ankle")


def extremities_over_frames(
    skeleton: Skeleton, capture: Capture, frames: list[str], template: Skeleton, floor: float
) -> tuple[Skeleton, dict[str, dict[str, float]]]:
    """``skeleton`` (fitted to the hull and rims) with each of :data:`EXTREMITIES` as long as
    the keypoints make it over ``frames`` (:func:`lengths_over_frames`) where its fitted length
    is off theirs by more than three standard deviations of their spread and ``floor``
    (metres, the fit's own resolution); returns it and, per bone changed, both lengths."""
    measured, record = lengths_over_frames(skeleton, capture, frames, template)
    lengths = skeleton.lengths.copy()
    changed = {}
    for name in EXTREMITIES:
        bone, spread = skeleton.bone_names.index(name), record[name]["spread_m"]
        fitted, detected = float(lengths[bone]), float(measured.lengths[bone])
        if spread is not None and abs(detected - fitted) > max(3 * 1.4826 * spread, floor):
            lengths[bone] = detected
            changed[name] = {"fitted_m": round(fitted, 4), "keypoints_m": round(detected, 4)}
    return skeleton.with_lengths(lengths), changed


class KeypointsUnusable(CaptureError):
    """The detections cannot place a skeleton (a person found in fewer than two views, a
    joint no two views agree on); `mvcap skeleton` then fits by the hull method."""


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
        raise KeypointsUnusable(
            f"the pose detector found a person in {(found > 0).sum()} of {len(cameras)} views, "
            "and the keypoints method needs two"
        )
    result = triangulate(cameras, detections.uv, detections.confidence, options, MIRROR, masks)
    joints = joints_from_landmarks(result.points, joint_weights(template))
    joints = _leaves_filled(joints, template.positions)
    lost = [NAMES[j] for j in np.flatnonzero(~np.isfinite(joints).all(axis=1))]
    if lost:
        raise KeypointsUnusable(
            f"no two views agree on the {', '.join(lost)}, which the keypoints method cannot "
            "place then"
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
