"""Robust multi-view triangulation of 2D keypoints: RANSAC over views, confidence-weighted
linear triangulation in undistorted coordinates, and per view a choice between the keypoints'
labels and their mirror image (a detector that sees a person from behind swaps left and right).

Each keypoint is found on its own: every pair of views that detects it confidently proposes a
point (DLT on the undistorted, normalised image coordinates, so lens distortion is respected);
the proposal with the largest sum of the confidences of the views that agree with it
(re-projection within ``inlier_px``) is kept, unconfident views voting too (a wrist seen behind
the body: on a CMU window two views that agreed on a wrong wrist at 0.98 and 0.90 outvoted two
right ones at 0.87 and 0.75, and three more saw it right at under 0.2), and it is triangulated
again from the confident views that agree, weighted by the detector's confidence.
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from recon.camera import Camera
from recon.errors import ReconError


@dataclass(frozen=True)
class TriangulationOptions:
    """Attributes:
    min_confidence: detections below this confidence (0-1) are not used.
    inlier_share: a view agrees with a 3D point when it re-projects within this share of the
        view's image diagonal of the detection (0.03: 20 px at 644x486, 66 px at 1080x1920;
        the detector's own scatter is about 1 % of the image, a wrong view tens of percent).
    """

    min_confidence: float = 0.5
    inlier_share: float = 0.03

    def __post_init__(self):
        if not 0 <= self.min_confidence <= 1:
            raise ReconError(f"min_confidence {self.min_confidence}: must be in [0, 1]")
        if not 0 < self.inlier_share < 1:
            raise ReconError(f"inlier_share {self.inlier_share}: must be in (0, 1)")


@dataclass(frozen=True, eq=False)
class Triangulated:
    """Attributes:
    points: ``(K, 3) float64`` metres, NaN where fewer than two views agree.
    inliers: ``(V, K) bool``, the views each point was triangulated from.
    errors: ``(V, K) float64`` re-projection distance (pixels) of each detection, NaN where the
        view has none.
    swapped: ``(V,) bool``: the views whose labels were mirrored.
    """

    points: np.ndarray
    inliers: np.ndarray
    errors: np.ndarray
    swapped: np.ndarray


def triangulate(
    cameras: Sequence[Camera],
    uv: np.ndarray,
    confidence: np.ndarray,
    options: TriangulationOptions = TriangulationOptions(),
    mirror: np.ndarray | None = None,
) -> Triangulated:
    """Triangulate ``K`` keypoints detected in ``V`` views.

    Args:
        cameras: the ``V`` views' cameras (with their distortion).
        uv: ``(V, K, 2)`` detections in pixels (NaN: not detected).
        confidence: ``(V, K)`` the detector's confidence in [0, 1].
        mirror: ``(K,) int`` the label each keypoint has in the mirror image (left and right
            exchanged), or ``None``: each view is then taken as labelled. With it, every view
            whose mirrored labels agree better with the other views is mirrored.
    """
    uv = np.asarray(uv, dtype=np.float64)
    confidence = np.where(np.isfinite(uv).all(axis=2), np.asarray(confidence, float), 0.0)
    if uv.shape[:1] != (len(cameras),) or uv.shape[2:] != (2,) or confidence.shape != uv.shape[:2]:
        raise ReconError(f"{len(cameras)} cameras need (V, K, 2) detections, got {uv.shape}")
    swapped = np.zeros(len(cameras), bool)
    if mirror is not None:
        mirror = np.asarray(mirror, dtype=np.int64)
        for view in range(len(cameras)):
            swapped[view] = _mirrored_fits_better(cameras, uv, confidence, options, mirror, view)
        uv = np.where(swapped[:, None, None], uv[:, mirror], uv)
        confidence = np.where(swapped[:, None], confidence[:, mirror], confidence)
    points, inliers = _robust_points(cameras, uv, confidence, options)
    errors = reprojection_errors(cameras, points, uv)
    return Triangulated(points, inliers, errors, swapped)


def reprojection_errors(cameras: Sequence[Camera], points: np.ndarray, uv: np.ndarray):
    """``(V, K)`` pixel distance between ``points (K, 3)`` projected and ``uv (V, K, 2)``."""
    projected = np.stack([cam.project(points)[0] for cam in cameras])
    return np.linalg.norm(projected - uv, axis=2)


def _mirrored_fits_better(cameras, uv, confidence, options, mirror, view) -> bool:
    """Whether the ``view``'s mirrored labels re-project closer to the points the other views
    give than its own (errors capped at the inlier distance, so that one lost keypoint does
    not decide)."""
    others = [v for v in range(len(cameras)) if v != view]
    if len(others) < 2:
        return False
    points, _ = _robust_points(
        [cameras[v] for v in others], uv[others], confidence[others], options
    )
    cap = _inlier_px(cameras[view], options)
    used = confidence[view] >= options.min_confidence
    cost = []
    for labels in (np.arange(uv.shape[1]), mirror):
        error = reprojection_errors([cameras[view]], points, uv[view, labels][None])[0]
        ok = used[labels] & np.isfinite(error)
        cost.append(np.minimum(error[ok], cap).sum() + cap * (~ok).sum())
    return bool(cost[1] < cost[0])


def _inlier_px(camera: Camera, options: TriangulationOptions) -> float:
    return options.inlier_share * float(np.hypot(camera.width, camera.height))


def _robust_points(cameras, uv, confidence, options) -> tuple[np.ndarray, np.ndarray]:
    """``(K, 3)`` points and ``(V, K)`` inliers, each keypoint by RANSAC over view pairs."""
    n_views, n_points = confidence.shape
    normalised = np.full(uv.shape, np.nan)
    for v, cam in enumerate(cameras):
        seen = np.isfinite(uv[v]).all(axis=1)
        if seen.any():
            normalised[v, seen] = cam.normalized_from_pixels(uv[v, seen])
    limits = np.array([_inlier_px(cam, options) for cam in cameras])
    points = np.full((n_points, 3), np.nan)
    inliers = np.zeros((n_views, n_points), bool)
    for k in range(n_points):
        threshold = max(options.min_confidence, 1e-9)
        usable = np.flatnonzero(confidence[:, k] >= threshold)
        voters = np.flatnonzero(confidence[:, k] > 0)
        best, best_score = None, 0.0
        for pair in itertools.combinations(usable, 2):
            guess = _dlt(cameras, normalised[:, k], confidence[:, k], list(pair))
            voting = _agreeing(cameras, guess, uv[:, k], voters, limits)
            score = confidence[voting, k].sum()
            if score > best_score + 1e-12:
                best, best_score = voting[confidence[voting, k] >= threshold], score
        if best is None:
            continue
        point = _dlt(cameras, normalised[:, k], confidence[:, k], list(best))
        agree = _agreeing(cameras, point, uv[:, k], usable, limits)
        if agree.size >= 2:
            points[k] = _dlt(cameras, normalised[:, k], confidence[:, k], list(agree))
            inliers[agree, k] = True
    return points, inliers


def _agreeing(cameras, point, uv, usable, limits) -> np.ndarray:
    """The ``usable`` views in front of which ``point`` re-projects within their limit."""
    if not np.isfinite(point).all():
        return np.empty(0, np.int64)
    keep = []
    for v in usable:
        projected, depth = cameras[v].project(point[None])
        error = np.linalg.norm(projected[0] - uv[v])
        if depth[0] > 0 and error <= limits[v]:
            keep.append(v)
    return np.asarray(keep, np.int64)


def _dlt(cameras, xy: np.ndarray, weights: np.ndarray, views: list[int]) -> np.ndarray:
    """The point ``(3,)`` whose projections best meet normalised ``xy (V, 2)`` in ``views``,
    rows weighted by ``weights``: the smallest singular vector of the stacked DLT rows."""
    rows = []
    for v in views:
        P = np.hstack([cameras[v].R, cameras[v].t[:, None]])
        x, y = xy[v]
        rows += [weights[v] * (x * P[2] - P[0]), weights[v] * (y * P[2] - P[1])]
    _, _, vt = np.linalg.svd(np.asarray(rows))
    h = vt[-1]
    return h[:3] / h[3] if abs(h[3]) > 1e-12 else np.full(3, np.nan)
