"""The skeleton from a 2D pose detector: MediaPipe's landmarks in every view (the keypoint
step's, CAPTURE/keypoints/), triangulated robustly (:mod:`recon.triangulation`: RANSAC over
views, confidence weights, distortion, a left/right mirror per view), then mapped onto mvcap's
human joints (:mod:`data_tools.detect.landmarks`); where few cameras see the subject, each
bone as long as the keypoints make it over several frames (:func:`lengths_over_frames`), and
where many do, the hands and ankles (:func:`extremities_over_frames`); where few do, left and
right as most of those frames read them (:func:`left_right_over_frames`)."""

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
from tracking.body_fit import BodyFitOptions, fit_body_to_rims
from tracking.human import MIRRORED, NAMES, PARENTS, human_template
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


def window_joints(capture: Capture, frames: list[str], template: Skeleton) -> np.ndarray:
    """``(F, 16, 3)`` the joints (metres) of the keypoints triangulated at each of ``frames``,
    each view's left and right resolved against the others (:func:`resolved_landmarks`), the
    spine's joints placed as in ``template``; NaN at a frame without stored keypoints."""
    weights = joint_weights(template)
    joints = np.full((len(frames), len(NAMES), 3), np.nan)
    for i, frame in enumerate(frames):
        found = resolved_landmarks(capture, frame)
        if found is not None:
            joints[i] = joints_from_landmarks(found[2].points, weights)
    return joints


def left_right_over_frames(
    start: Skeleton, joints: np.ndarray
) -> tuple[Skeleton, np.ndarray, dict]:
    """``start`` (the keypoints' joints at the fitted frame) with left and right exchanged
    where most of the window's other frames read them the other way, and the window's
    ``joints (F, 16, 3)`` (the fitted frame first) each read as its predecessor; and the votes.

    Each frame's triangulation takes the left and right that most of its views read, and a
    detector that sees a person from behind often labels it as if from the front: at a frame
    where most views see the back, the whole skeleton is mirrored (002_05 at 4 of its 12
    cameras: 24.6 cm from the true joints as fitted, 2.2 mirrored). The frames are followed
    one to the next (a subject who turns round is followed); at each the reading nearer the
    one before is kept, and it counts for the fitted frame's reading or against it."""
    mirror = np.array(MIRRORED)
    previous, flips = start.positions, {}
    aligned = joints.copy()
    for i, frame in enumerate(joints):
        seen = np.isfinite(frame).all(axis=1) & np.isfinite(frame[mirror]).all(axis=1)
        if not seen.any():
            continue
        same = np.linalg.norm(frame[seen] - previous[seen], axis=1).mean()
        other = np.linalg.norm(frame[mirror][seen] - previous[seen], axis=1).mean()
        flips[i] = bool(other < same)
        aligned[i] = frame[mirror] if flips[i] else frame
        previous = np.where(np.isfinite(aligned[i]), aligned[i], previous)
    others = [flip for i, flip in flips.items() if i > 0]
    votes = {"frames_as_fitted": others.count(False), "frames_mirrored": others.count(True)}
    if votes["frames_mirrored"] <= votes["frames_as_fitted"]:
        return start, aligned, votes | {"fitted_frame_mirrored": False}
    mirrored = Skeleton(start.names, start.parents, start.positions[mirror])
    return mirrored, aligned[:, mirror], votes | {"fitted_frame_mirrored": True}


def mirrored_bones(skeleton: Skeleton) -> np.ndarray:
    """``(B,)`` each bone's index in the mirror image of mvcap's human ``skeleton``."""
    child = {c: b for b, (_, c) in enumerate(skeleton.bones)}
    return np.array([child[MIRRORED[c]] for _, c in skeleton.bones])


def lengths_over_frames(skeleton: Skeleton, joints: np.ndarray) -> tuple[Skeleton, dict]:
    """``skeleton`` with each bone as long as the median of its lengths in the triangulated
    ``joints (F, 16, 3)`` of several frames (:func:`window_joints`; its direction kept), and
    per bone the frames that measured it and their spread (metres, median absolute
    deviation). One frame's triangulation from few views is a few centimetres off per joint;
    the bones of a body do not change."""
    bones = skeleton.bones
    lengths = np.linalg.norm(joints[:, bones[:, 1]] - joints[:, bones[:, 0]], axis=2)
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


# The joints between landmarks that the outlines place on a loose hull: the bend of the torso,
# which a side view's outline shows (on the four-camera suite the template's shares put the
# chest 3.5-9.5 cm off, the rims 0.2-3.4). Not the pelvis: its rims are the thighs' and the
# lower torso's, and they moved it 4.6-6.2 cm off on CMU subject 5, where the hips put it 1.
RIM_JOINTS = ("chest", "neck")


def loose_hull_skeleton(
    start: Skeleton,
    radii: np.ndarray,
    rays: tuple[np.ndarray, np.ndarray],
    edge: float,
    body: BodyFitOptions,
    frames: tuple[Capture, list[str]],
    template: Skeleton,
) -> tuple[Skeleton, Skeleton, dict]:
    """The keypoints' skeleton where the hull is too loose to fit it to: ``start`` (the fitted
    frame's joints) with left and right as the window's ``frames`` (the capture, its frame
    ids, the fitted one first) read them (:func:`left_right_over_frames`), each bone as long
    as they make it (:func:`lengths_over_frames`), only :data:`RIM_JOINTS` fitted to the rim
    ``rays`` (spacing ``edge`` metres) with the capsules' ``radii (B,)``. Returns the start
    kept, the skeleton and what was measured."""
    start, joints, sides = left_right_over_frames(start, window_joints(*frames, template))
    skeleton, lengths = lengths_over_frames(start, joints)
    held = tuple(n for n in skeleton.names if n not in RIM_JOINTS)
    skeleton, _ = fit_body_to_rims(skeleton, radii, *rays, edge, body, held=held)
    record = {"lengths": lengths, "joints": "keypoints", "from_rims": list(RIM_JOINTS)}
    return start, skeleton, record | {"left_right": sides}


# Bones whose body goes on past their joint (a hand past the palm's centre, a foot below the
# ankle): a capsule fitted to the hull or the rims reaches to the fingertips or the sole, and
# only the detector knows where the joint is.
EXTREMITIES = ("l_hand", "r_hand", "l_ankle", "r_ankle")


def extremities_over_frames(
    skeleton: Skeleton, joints: np.ndarray, floor: float
) -> tuple[Skeleton, dict[str, dict[str, float]]]:
    """``skeleton`` (fitted to the hull and rims) with each of :data:`EXTREMITIES` as long as
    the triangulated ``joints (F, 16, 3)`` of several frames make it
    (:func:`lengths_over_frames`) where its fitted length is off theirs by more than three
    standard deviations of their spread and ``floor`` (metres, the fit's own resolution);
    returns it and, per bone changed, both lengths."""
    measured, record = lengths_over_frames(skeleton, joints)
    lengths = skeleton.lengths.copy()
    changed = {}
    for name in EXTREMITIES:
        bone, spread = skeleton.bone_names.index(name), record[name]["spread_m"]
        fitted, detected = float(lengths[bone]), float(measured.lengths[bone])
        if spread is not None and abs(detected - fitted) > max(3 * 1.4826 * spread, floor):
            lengths[bone] = detected
            changed[name] = {"fitted_m": round(fitted, 4), "keypoints_m": round(detected, 4)}
    return skeleton.with_lengths(lengths), changed


# Frames whose keypoints check a tight hull's fit: each costs a triangulation (3 s at 12
# views), and ten give their spread.
EXTREMITY_FRAMES = 10


def tight_hull_keypoints(
    skeleton: Skeleton,
    radii: np.ndarray,
    capture: Capture,
    window: list[str],
    template: Skeleton,
    floor: float,
) -> tuple[Skeleton, np.ndarray, dict]:
    """A skeleton fitted on a tight hull (metres, its capsules' ``radii (B,)``) with left and
    right as most of the keypoints of the ``window``'s frames read them (the fitted one
    first; at most :data:`EXTREMITY_FRAMES` of them, spread: :func:`left_right_over_frames`)
    and the hands and ankles where they put them (:func:`extremities_over_frames`, ``floor``
    metres): a capsule fitted to a hand's hull reaches to the fingertips, 8 cm past the joint
    on a body with hands. Returns them and what was measured."""
    every = window[:: -(-len(window) // EXTREMITY_FRAMES)]
    skeleton, joints, sides = left_right_over_frames(
        skeleton, window_joints(capture, every, template)
    )
    if sides["fitted_frame_mirrored"]:
        radii = radii[mirrored_bones(skeleton)]
    skeleton, changed = extremities_over_frames(skeleton, joints, floor)
    return skeleton, radii, {"extremities_from_keypoints": changed, "left_right": sides}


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
