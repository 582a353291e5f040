"""Simulated 2D pose detections of a synthetic capture, from its true joints: what a detector
like MediaPipe gives on real footage, with the noise, lost keypoints, gross errors and
left/right mix-ups measured on the real recordings (docs/tracking.md, "Few cameras"), written
as CAPTURE/keypoints/ the way `mvcap keypoints` writes a detector's.

Why not MediaPipe on the renders: on a capsule body it places wrists tens of centimetres off
(a capsule has no hand, face or clothes for it to read), which says nothing about real footage.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from data_tools.capture.load import load_capture
from data_tools.files.digest import file_digest
from data_tools.files.keypoints import Detected, keypoints_path, write_keypoints
from data_tools.files.track import read_track

N_LANDMARKS = 33
# MediaPipe's landmarks a joint of mvcap's human is made of (data_tools.detect.landmarks):
# each gets the joint's projection, so that the mapping gives the joint back.
LANDMARKS = {
    "head": (7, 8),
    "l_shoulder": (11,),
    "r_shoulder": (12,),
    "l_elbow": (13,),
    "r_elbow": (14,),
    "l_hand": (15, 17, 19),
    "r_hand": (16, 18, 20),
    "l_hip": (23,),
    "r_hip": (24,),
    "l_knee": (25,),
    "r_knee": (26,),
    "l_ankle": (27,),
    "r_ankle": (28,),
}


@dataclass(frozen=True)
class DetectorModel:
    """How the simulated detector errs (shares are of the image's diagonal). The defaults are
    MediaPipe's on the two real recordings (``python -m bench detector_noise``: the
    re-projection errors of each frame's keypoints triangulated from all four cameras), a
    little worse where a figure is uncertain: noise 0.31 % per axis on the Pose2Sim demo and
    0.18 % on uu (a four-view triangulation absorbs about a fifth of it, so 0.4 %); gross
    errors (over 5 %) 0.2 % and 0 % (1 %); lost keypoints 3.6 % and 8.3 % (6 %); views read
    mirrored: the demo's cam02, which has the subject's back for much of the take, at 12 of
    its 50 frames, no other view of either recording at any (so 25 % from behind, 1 % else).

    Attributes:
        noise: standard deviation of a keypoint's position per axis.
        lost: chance that a keypoint is not confident (confidence under 0.5).
        gross: chance that a keypoint lands far off (``gross_share`` of the diagonal).
        swapped: chance that a view's left and right are mixed up at a frame.
        from_behind: chance that a view that sees the subject's back labels it as if from the
            front (left and right mixed up).
        seed: the random stream.
    """

    noise: float = 0.004
    lost: float = 0.06
    gross: float = 0.01
    gross_share: float = 0.08
    swapped: float = 0.01
    from_behind: float = 0.25
    seed: int = 0


def simulate_keypoints(root: Path, model: DetectorModel = DetectorModel()) -> int:
    """Write CAPTURE/keypoints/<frame>.json for every frame of the capture at ``root`` from its
    ground_truth/joints.json; returns the number of frames written."""
    capture = load_capture(root, with_skeleton=False)
    truth = read_track(Path(root) / "ground_truth" / "joints.json")
    rng = np.random.default_rng(model.seed)
    name = f"simulated from the true joints ({model})"
    for frame in capture.frames:
        joints = truth.positions_of(frame)
        at = dict(zip(truth.joints, joints))
        cameras = {}
        for cam in capture.cameras:
            uv, confidence = _detected(cam, at, model, rng)
            digest = file_digest(capture.image_paths[cam.name][frame])
            cameras[cam.name] = Detected(uv, confidence, 0, digest, name)
        write_keypoints(keypoints_path(root, frame), cameras)
    return len(capture.frames)


def _detected(cam, at: dict, model: DetectorModel, rng) -> tuple[np.ndarray, np.ndarray]:
    """``(33, 2)`` pixels and ``(33,)`` confidences of one view."""
    names = [n for n in LANDMARKS if n in at]
    projected, depth = cam.project(np.array([at[n] for n in names]))
    diagonal = float(np.hypot(cam.width, cam.height))
    noisy = projected + rng.normal(scale=model.noise * diagonal, size=projected.shape)
    gross = rng.random(len(names)) < model.gross
    angle = rng.uniform(0, 2 * np.pi, len(names))
    noisy[gross] += (
        model.gross_share * diagonal * np.stack([np.cos(angle), np.sin(angle)], 1)[gross]
    )
    confidence = np.where(
        rng.random(len(names)) < model.lost,
        rng.uniform(0.05, 0.45, len(names)),
        rng.uniform(0.6, 1.0, len(names)),
    )
    confidence[depth <= 0] = 0.0
    if _mixed_up(cam, at, model, rng):
        names = [_other_side(n) for n in names]
    uv, scores = np.full((N_LANDMARKS, 2), np.nan), np.zeros(N_LANDMARKS)
    for n, point, score in zip(names, noisy, confidence):
        uv[list(LANDMARKS[n])] = point
        scores[list(LANDMARKS[n])] = score
    return uv, scores


def _mixed_up(cam, at: dict, model: DetectorModel, rng) -> bool:
    """Whether the view labels left as right at this frame: from behind, as the detector reads
    a person from the front, with chance ``from_behind``; else with chance ``swapped``."""
    left = at["l_hip"] - at["r_hip"]
    up = at["head"] - 0.5 * (at["l_ankle"] + at["r_ankle"])
    forward = np.cross(left, up)
    behind = (cam.centre - at["pelvis"]) @ forward < 0
    return bool(rng.random() < (model.from_behind if behind else model.swapped))


def _other_side(name: str) -> str:
    if name.startswith("l_"):
        return "r_" + name[2:]
    if name.startswith("r_"):
        return "l_" + name[2:]
    return name
