"""2D keypoints as evidence of the pose: the cameras that saw them, the detections of one
frame, and the markers on the model that the detections are of.

A detector's landmark is not the skeleton's joint: its hip sits higher and wider than a
hull's medial axis, its elbow on the outside of the arm. So each keypoint is a *marker* carried
rigidly by one bone, at the place the keypoints put it at the model's frame (the joint plus the
offset measured there, :func:`place_markers`), and the tracker fits the markers' projections to
the detections, not the joints'.

Cameras are pinholes here: the caller removes lens distortion from the detections (so this
library needs no camera model of its own) and gives each view's rotation, translation and focal
lengths, which turn a residual in normalised coordinates into pixels.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tracking.errors import TrackingError
from tracking.skeleton import Skeleton


@dataclass(frozen=True, eq=False)
class KeypointViews:
    """``V`` cameras: world to camera ``x_c = R x + t``.

    Attributes:
        R: ``(V, 3, 3) float64``; ``t``: ``(V, 3) float64`` metres.
        focal: ``(V, 2) float64`` focal lengths in pixels (fx, fy).
    """

    R: np.ndarray
    t: np.ndarray
    focal: np.ndarray

    def __post_init__(self):
        R, t, focal = (np.asarray(a, dtype=np.float64) for a in (self.R, self.t, self.focal))
        n = len(R)
        if R.shape != (n, 3, 3) or t.shape != (n, 3) or focal.shape != (n, 2):
            raise TrackingError("keypoint views need R (V, 3, 3), t (V, 3) and focal (V, 2)")
        if not (np.isfinite(R).all() and np.isfinite(t).all() and (focal > 0).all()):
            raise TrackingError("keypoint views need finite poses and positive focal lengths")
        for name, value in (("R", R), ("t", t), ("focal", focal)):
            object.__setattr__(self, name, value)

    @property
    def n_views(self) -> int:
        return len(self.R)

    def project(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(V, K, 2)`` normalised image coordinates of ``points (K, 3)`` and ``(V, K)``
        depths, metres (a point behind a camera has depth <= 0)."""
        camera = np.einsum("vij,kj->vki", self.R, points) + self.t[:, None, :]
        depth = camera[..., 2]
        with np.errstate(divide="ignore", invalid="ignore"):
            xy = camera[..., :2] / depth[..., None]
        return xy, depth


@dataclass(frozen=True, eq=False)
class KeypointFrame:
    """One frame's detections of the model's ``K`` markers in ``V`` views.

    Attributes:
        xy: ``(V, K, 2) float64`` undistorted normalised image coordinates (NaN: not seen).
        confidence: ``(V, K) float64`` the detector's confidence in [0, 1] (0: not seen).
    """

    xy: np.ndarray
    confidence: np.ndarray

    def __post_init__(self):
        xy = np.asarray(self.xy, dtype=np.float64)
        confidence = np.asarray(self.confidence, dtype=np.float64)
        if xy.ndim != 3 or xy.shape[2] != 2 or confidence.shape != xy.shape[:2]:
            raise TrackingError("keypoints need xy (V, K, 2) and confidence (V, K)")
        seen = np.isfinite(xy).all(axis=2) & np.isfinite(confidence)
        confidence = np.where(seen, np.clip(np.nan_to_num(confidence), 0.0, 1.0), 0.0)
        object.__setattr__(self, "xy", np.where(seen[..., None], xy, np.nan))
        object.__setattr__(self, "confidence", confidence)

    @property
    def n_seen(self) -> int:
        return int((self.confidence > 0).sum())


@dataclass(frozen=True, eq=False)
class Markers:
    """Points carried rigidly by bones, one per keypoint.

    Attributes:
        joints: ``(K,) int64`` the skeleton joint each keypoint is of.
        bones: ``(K,) int64`` the bone that carries each marker (:attr:`Skeleton.bones` order).
        rest: ``(K, 3) float64`` marker positions in the reference pose, metres.
        mirror: ``(K,) int64`` the marker each one is on the body's other side (itself on the
            middle), or ``None``: a detector that mixes up left and right in a view (a person
            seen from behind) is then read either way, whichever fits (the term's refresh).
    """

    joints: np.ndarray
    bones: np.ndarray
    rest: np.ndarray
    mirror: np.ndarray | None = None

    def posed(self, R: np.ndarray, t: np.ndarray) -> np.ndarray:
        """``(K, 3)`` marker positions under bone transforms ``R (B, 3, 3)``, ``t (B, 3)``."""
        return np.einsum("kij,kj->ki", R[self.bones], self.rest) + t[self.bones]


def carrying_bones(skeleton: Skeleton, joints: np.ndarray) -> np.ndarray:
    """``(K,) int64``: the bone that moves each joint: the bone ending at it, or for the root
    the first bone leaving it (it turns with the root's rotation)."""
    joints = np.asarray(joints, dtype=np.int64)
    children = skeleton.bones[:, 1]
    ending = {int(c): b for b, c in enumerate(children)}
    leaving = int(np.flatnonzero(skeleton.bones[:, 0] == 0)[0])
    return np.array([ending.get(int(j), leaving) for j in joints], dtype=np.int64)


def place_markers(
    skeleton: Skeleton,
    joints: np.ndarray,
    points: np.ndarray,
    reach: np.ndarray,
    mirror: np.ndarray | None = None,
) -> Markers:
    """Markers for keypoints of ``joints (K,)`` at ``points (K, 3)`` (metres, the keypoints
    triangulated at the model's frame; NaN where they were not), each kept where it lies
    within ``reach (K,)`` metres of its joint (a limb's radius: a landmark lies on the body),
    else put on the joint itself; ``mirror``: see :class:`Markers`."""
    joints = np.asarray(joints, dtype=np.int64)
    at = skeleton.positions[joints]
    points = np.asarray(points, dtype=np.float64)
    offset = np.linalg.norm(points - at, axis=1)
    kept = np.isfinite(offset) & (offset <= np.asarray(reach, dtype=np.float64))
    rest = np.where(kept[:, None], points, at)
    twins = None if mirror is None else np.asarray(mirror, dtype=np.int64)
    return Markers(joints, carrying_bones(skeleton, joints), rest, twins)
