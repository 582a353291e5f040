"""The tracker's keypoints from CAPTURE/keypoints/: each frame's detections in the cameras the
run uses, as mvcap's human joints in undistorted coordinates, and the markers placed where the
model's frame's keypoints put them.

The markers are placed from the model's frame's keypoints triangulated robustly, each view's
left and right resolved against the others (:func:`resolved_landmarks`); later frames' views
are read either way by the tracker itself, whichever fits the pose (a detector labels a
subject seen from behind as if from the front). The joints the detector marks are those of
:data:`TRACKED`; the pelvis, chest and neck, which no landmark marks, are not fitted (they are
means of the hips and shoulders, and would count them twice).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from data_tools.capture.load import Capture
from data_tools.detect.landmarks import joint_confidence, joints_from_landmarks
from data_tools.files.digest import file_digest
from data_tools.files.keypoints import keypoints_path
from data_tools.keypoints.views import resolved_landmarks, stored_landmarks
from data_tools.track.settings import TrackSettings
from tracking.human import NAMES, other_side
from tracking.keypoints import KeypointFrame, KeypointViews, Markers, place_markers
from tracking.skeleton import Skeleton

TRACKED = tuple(n for n in NAMES if n not in ("pelvis", "chest", "neck"))
# How far (a share of the skeleton's height) a marker may sit from its joint at the model's
# frame: a landmark lies on the body's surface, a limb's radius or so from its axis (the
# detector's hips sit 5-10 cm above and outside a hull's); farther, the keypoint was wrong.
REACH_SHARE = 0.08


@dataclass(frozen=True, eq=False)
class TrackedKeypoints:
    """What the tracker is given: ``markers`` on the model, the ``views`` of ``cameras``, and
    one :class:`KeypointFrame` per frame id that has detections (``None`` where none), as the
    detector labelled them (the tracker reads each view either way)."""

    markers: Markers
    views: KeypointViews
    cameras: tuple[str, ...]
    frames: dict[str, KeypointFrame | None]


@dataclass(frozen=True, eq=False)
class KeypointSource:
    """Where the tracking step's keypoints come from: CAPTURE/keypoints/ for ``frames`` in the
    cameras of ``capture`` (those the run uses), unless ``settings`` turn them off.
    ``on_joints``: the skeleton's joints are the detector's keypoints (`mvcap skeleton` kept
    them, few cameras), so the markers are the joints; else each is placed where the model's
    frame's keypoints put it (a rim or hull fit puts joints on the body's medial axis, the
    detector does not)."""

    capture: Capture
    skeleton: Skeleton
    frames: list[str]
    settings: TrackSettings
    on_joints: bool = False

    @property
    def enabled(self) -> bool:
        return self.settings.tracker.keypoints.weight > 0

    @property
    def record(self) -> dict:
        """What the step's fingerprint holds of them: the cameras and each frame's file digest."""
        if not self.enabled:
            return {}
        files = {}
        for frame in self.frames:
            path = keypoints_path(self.capture.root, frame)
            files[frame] = file_digest(path) if path.is_file() else "missing"
        return {"cameras": self.capture.camera_names, "files": files, "on_joints": self.on_joints}

    def load(self) -> tuple[TrackedKeypoints | None, str]:
        """The tracker's keypoints, or ``None`` and why not."""
        if not self.enabled:
            return None, "turned off (keypoints.weight 0)"
        return tracked_keypoints(self.capture, self.skeleton, self.frames, self.on_joints)


def tracked_keypoints(
    capture: Capture, skeleton: Skeleton, frames: list[str], on_joints: bool = False
) -> tuple[TrackedKeypoints | None, str]:
    """The keypoints of ``frames`` in ``capture``'s cameras (those the run uses), or ``None``
    and why not (no detections, a skeleton that is not mvcap's human, nothing detected at the
    model's frame); ``on_joints``: see :class:`KeypointSource`."""
    missing = [n for n in TRACKED if n not in skeleton.names]
    if missing:
        return None, "the skeleton is not mvcap's human (keypoints name its joints)"
    present = [f for f in frames if keypoints_path(capture.root, f).is_file()]
    if frames[0] not in present:
        return None, f"no detections at frame {frames[0]} (run `mvcap keypoints`)"
    cameras = list(capture.cameras)
    columns = [NAMES.index(n) for n in TRACKED]
    detected = {}
    for frame in frames:
        found = stored_landmarks(capture, frame) if frame in present else None
        if found is None:
            detected[frame] = None
            continue
        uv, confidence, _ = found
        pixels = joints_from_landmarks(uv)[:, columns]
        xy = np.stack([_normalised(cam, p) for cam, p in zip(cameras, pixels)])
        detected[frame] = KeypointFrame(xy, joint_confidence(confidence)[:, columns])
    if detected[frames[0]].n_seen == 0:
        return None, f"the detector found nobody at frame {frames[0]}"
    first = resolved_landmarks(capture, frames[0])[2].points
    first = joints_from_landmarks(first)[columns]
    joints = np.array([skeleton.index(n) for n in TRACKED])
    reach = np.full(len(joints), 0.0 if on_joints else REACH_SHARE * _height(skeleton))
    twins = [TRACKED.index(other_side(n)) for n in TRACKED]
    markers = place_markers(skeleton, joints, first, reach, twins)
    views = KeypointViews(
        np.stack([c.R for c in cameras]),
        np.stack([c.t for c in cameras]),
        np.stack([np.diag(c.K)[:2] for c in cameras]),
    )
    names = tuple(c.name for c in cameras)
    return TrackedKeypoints(markers, views, names, detected), ""


def _normalised(camera, pixels: np.ndarray) -> np.ndarray:
    """``(K, 2)`` undistorted normalised coordinates of ``pixels (K, 2)`` (NaN kept)."""
    out = np.full(pixels.shape, np.nan)
    seen = np.isfinite(pixels).all(axis=1)
    if seen.any():
        out[seen] = camera.normalized_from_pixels(pixels[seen])
    return out


def _height(skeleton: Skeleton) -> float:
    extent = skeleton.positions.max(axis=0) - skeleton.positions.min(axis=0)
    return float(extent.max())
