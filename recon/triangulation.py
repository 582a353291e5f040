"""Robust multi-view triangulation of 2D keypoints: RANSAC over views, confidence-weighted
linear triangulation in undistorted coordinates, and per view a choice between the keypoints'
labels and their mirror image (a detector that sees a person from behind swaps left and right).

Each keypoint is found on its own: every pair of views that detects it confidently proposes a
point (DLT on the undistorted, normalised image coordinates, so lens distortion is respected),
scored as in MSAC: each view that agrees with it (re-projection within ``inlier_px``) gives its
confidence times ``1 - (error / limit)^2``, unconfident views voting too (a wrist seen behind
the body: on a CMU window two views that agreed on a wrong wrist at 0.98 and 0.90 outvoted two
right ones at 0.87 and 0.75, and three more saw it right at under 0.2). The best is
triangulated again from the confident views that agree, weighted by the detector's confidence
(twice).

With silhouettes, each view whose silhouette a proposal falls outside of votes against it, up
to a whole view's weight: a joint lies inside the body, so inside every silhouette (on a CMU window
two confident views agreeing on a wrong elbow at the head outvoted the right one, 20 px
outside six silhouettes).
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from checks.numbers import Range, between, check
from recon.camera import Camera
from recon.errors import ReconError
from recon.silhouette import signed_distance_map


@dataclass(frozen=True)
class TriangulationOptions:
    """Attributes:
    min_confidence: detections below this confidence (0-1) are not used.
    inlier_share: a view agrees with a 3D point when it re-projects within this share of the
        view's image diagonal of the detection (0.03: 20 px at 644x486, 66 px at 1080x1920;
        the detector's own scatter is about 1 % of the image, a wrong view tens of percent).
    outside_share: a point this share of the image diagonal outside a view's silhouette, or
        further, has that view's whole vote against it, nearer a part of it (0.01: 8 px at
        644x486; a joint lies a limb's radius inside, a mask's edge is a pixel or two off).
    """

    min_confidence: float = 0.5
    inlier_share: float = 0.03
    outside_share: float = 0.01

    def __post_init__(self):
        share = Range(0, 1, open_low=True, open_high=True)
        check(
            self,
            ReconError,
            min_confidence=between(0, 1),
            inlier_share=share,
            outside_share=share,
        )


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
    masks: Sequence[np.ndarray] | None = None,
) -> Triangulated:
    """Triangulate ``K`` keypoints detected in ``V`` views.

    Args:
        cameras: the ``V`` views' cameras (with their distortion).
        uv: ``(V, K, 2)`` detections in pixels (NaN: not detected).
        confidence: ``(V, K)`` the detector's confidence in [0, 1].
        mirror: ``(K,) int`` the label each keypoint has in the mirror image (left and right
            exchanged), or ``None``: each view is then taken as labelled. With it, every view
            whose mirrored labels agree better with the other views is mirrored.
        masks: ``V`` silhouettes ``(H, W) bool``, or ``None``; with them a proposal loses up
            to a vote for each view it projects outside of (see the module docstring).
    """
    uv = np.asarray(uv, dtype=np.float64)
    confidence = np.where(np.isfinite(uv).all(axis=2), np.asarray(confidence, float), 0.0)
    if uv.shape[:1] != (len(cameras),) or uv.shape[2:] != (2,) or confidence.shape != uv.shape[:2]:
        raise ReconError(f"{len(cameras)} cameras need (V, K, 2) detections, got {uv.shape}")
    views = _Views(list(cameras), options, _silhouette_distances(cameras, masks))
    swapped = np.zeros(len(cameras), bool)
    if mirror is not None:
        mirror = np.asarray(mirror, dtype=np.int64)
        swapped = _mirror_choice(views, uv, confidence, mirror)
        uv, confidence = _read(uv, confidence, mirror, swapped)
    points, inliers = _robust_points(views, uv, confidence)
    errors = reprojection_errors(cameras, points, uv)
    return Triangulated(points, inliers, errors, swapped)


def reprojection_errors(cameras: Sequence[Camera], points: np.ndarray, uv: np.ndarray):
    """``(V, K)`` pixel distance between ``points (K, 3)`` projected and ``uv (V, K, 2)``."""
    projected = np.stack([cam.project(points)[0] for cam in cameras])
    return np.linalg.norm(projected - uv, axis=2)


@dataclass(frozen=True, eq=False)
class _Views:
    """The views a triangulation scores against: their cameras, options and, per view, the
    ``(H, W) float32`` signed pixel distance into its silhouette (``None``: no silhouettes)."""

    cameras: list[Camera]
    options: TriangulationOptions
    inside_px: list[np.ndarray] | None

    @property
    def inlier_px(self) -> np.ndarray:
        """``(V,)`` the agreement distance of each view, pixels."""
        return self.options.inlier_share * _diagonals(self.cameras)

    @property
    def confident(self) -> float:
        """The confidence from which a detection is triangulated from (above 0)."""
        return max(self.options.min_confidence, 1e-9)

    def subset(self, keep: list[int]) -> _Views:
        inside = None if self.inside_px is None else [self.inside_px[v] for v in keep]
        return _Views([self.cameras[v] for v in keep], self.options, inside)

    def project(self, points: np.ndarray) -> np.ndarray:
        """``(P, V, 2)`` pixels of ``points (P, 3)`` in each view, NaN where a point is not in
        front (or not finite)."""
        projected = np.full((len(points), len(self.cameras), 2), np.nan)
        finite = np.isfinite(points).all(axis=1)
        for v, cam in enumerate(self.cameras):
            uv, depth = cam.project(points[finite])
            projected[finite, v] = np.where((depth > 0)[:, None], uv, np.nan)
        return projected

    def outside(self, projected: np.ndarray) -> np.ndarray:
        """``(P,)`` the votes against points whose pixels are ``projected`` (``(P, V, 2)``,
        NaN: not in front): per silhouette, a point's pixel distance outside it over the
        outside distance, at most 1 (0 without silhouettes)."""
        votes = np.zeros(len(projected))
        if self.inside_px is None:
            return votes
        limits = self.options.outside_share * _diagonals(self.cameras)
        for v, (inside, limit) in enumerate(zip(self.inside_px, limits)):
            uv = projected[:, v]
            seen = np.isfinite(uv).all(axis=1)
            col, row = np.rint(uv[seen]).astype(int).T
            within = (row >= 0) & (row < inside.shape[0]) & (col >= 0) & (col < inside.shape[1])
            at = np.flatnonzero(seen)[within]
            votes[at] += np.clip(-inside[row[within], col[within]] / limit, 0.0, 1.0)
        return votes


def _silhouette_distances(cameras, masks) -> list[np.ndarray] | None:
    if masks is None:
        return None
    shapes = [(cam.height, cam.width) for cam in cameras]
    if len(masks) != len(cameras) or any(m.shape != s for m, s in zip(masks, shapes)):
        raise ReconError(f"{len(cameras)} cameras need a mask each of their image's size")
    return [signed_distance_map(np.asarray(m, bool)) for m in masks]


def _diagonals(cameras: Sequence[Camera]) -> np.ndarray:
    return np.array([float(np.hypot(cam.width, cam.height)) for cam in cameras])


def _read(uv, confidence, mirror, swapped) -> tuple[np.ndarray, np.ndarray]:
    """The detections with the views ``swapped`` ``(V,) bool`` read mirrored."""
    uv = np.where(swapped[:, None, None], uv[:, mirror], uv)
    return uv, np.where(swapped[:, None], confidence[:, mirror], confidence)


def _mirror_choice(views: _Views, uv, confidence, mirror) -> np.ndarray:
    """``(V,) bool``: the views to read mirrored. One view at a time, the one whose mirrored
    labels agree with the other views (as read so far) by the most over its own, until none
    does: judged against the others as detected, a view was mirrored wherever most of the
    others were (two of four views from behind, read mirrored, made every view mirrored).
    Then, were more than half the views mirrored, all are read the other way (the same body
    with every label swapped: the detector reads most views right); half and half, the more
    confident views keep their labels."""
    swapped = np.zeros(len(views.cameras), bool)
    for _ in range(len(swapped)):
        read = _read(uv, confidence, mirror, swapped)
        gains = [_mirror_gain(views, *read, mirror, v) for v in range(len(swapped))]
        best = int(np.argmax(gains))
        if gains[best] <= 0:
            break
        swapped[best] = not swapped[best]
    half = 2 * swapped.sum() == len(swapped)
    if 2 * swapped.sum() > len(swapped) or (
        half and confidence[swapped].mean() > confidence[~swapped].mean()
    ):
        swapped = ~swapped
    return swapped


def _mirror_gain(views: _Views, uv, confidence, mirror, view) -> float:
    """How much closer the ``view``'s labels read the other way re-project to the points the
    other views give than as they are read (errors capped at the inlier distance, so that one
    lost keypoint does not decide); 0 with fewer than two other views."""
    others = [v for v in range(len(views.cameras)) if v != view]
    if len(others) < 2:
        return 0.0
    points, _ = _robust_points(views.subset(others), uv[others], confidence[others])
    cap = views.inlier_px[view]
    used = confidence[view] >= views.options.min_confidence
    cost = []
    for labels in (np.arange(uv.shape[1]), mirror):
        error = reprojection_errors([views.cameras[view]], points, uv[view, labels][None])[0]
        ok = used[labels] & np.isfinite(error)
        cost.append(np.minimum(error[ok], cap).sum() + cap * (~ok).sum())
    return float(cost[0] - cost[1])


def _robust_points(views: _Views, uv, confidence) -> tuple[np.ndarray, np.ndarray]:
    """``(K, 3)`` points and ``(V, K)`` inliers, each keypoint by RANSAC over view pairs."""
    cameras = views.cameras
    n_views, n_points = confidence.shape
    normalised = np.full(uv.shape, np.nan)
    for v, cam in enumerate(cameras):
        seen = np.isfinite(uv[v]).all(axis=1)
        if seen.any():
            normalised[v, seen] = cam.normalized_from_pixels(uv[v, seen])
    points = np.full((n_points, 3), np.nan)
    inliers = np.zeros((n_views, n_points), bool)
    for k in range(n_points):
        weights, keypoint = confidence[:, k], (normalised[:, k], uv[:, k])
        pairs = list(itertools.combinations(np.flatnonzero(weights >= views.confident), 2))
        best = _best(views, keypoint, weights, pairs)
        for _ in range(2):  # again from the confident views that agree
            if best is None or set(best.agreeing) <= set(best.subset):
                break
            again = _best(views, keypoint, weights, [tuple(best.agreeing)])
            if again.score <= 0 or len(again.agreeing) < 2:
                break
            best = again
        if best is not None and best.score > 0 and len(best.agreeing) >= 2:
            points[k] = best.point
            inliers[list(best.subset), k] = True
    return points, inliers


@dataclass(frozen=True, eq=False)
class _Proposal:
    """A point triangulated from the views ``subset``: its MSAC score (see :func:`_best`)
    and the confident views that agree with it."""

    score: float
    point: np.ndarray
    agreeing: np.ndarray
    subset: tuple


def _best(views: _Views, keypoint, weights: np.ndarray, subsets: list[tuple]):
    """The highest-scoring (the first of equals) of the points that each of ``subsets`` (view
    index tuples of one size) gives one keypoint (``keypoint``: its normalised and pixel
    detections, each ``(V, 2)``; ``weights (V,)`` the detector's confidence), scored as in
    MSAC: each view that agrees gives its confidence times ``1 - (error / limit)^2``, each
    silhouette the point is outside of takes its vote (:meth:`_Views.outside`); ``None``
    without subsets."""
    if not subsets:
        return None
    xy, uv = keypoint
    points = _dlt(views.cameras, xy, weights, subsets)
    projected = views.project(points)
    error = np.where(weights > 0, np.linalg.norm(projected - uv, axis=2), np.nan)
    error = np.nan_to_num(error, nan=np.inf)
    limits = views.inlier_px
    agreement = np.maximum(1.0 - (error / limits) ** 2, 0.0)
    outside = views.outside(projected)
    scores = [float(weights @ a) - float(o) for a, o in zip(agreement, outside)]
    best = int(np.argmax(scores))
    confident = np.flatnonzero((error[best] <= limits) & (weights >= views.confident))
    return _Proposal(scores[best], points[best], confident, tuple(subsets[best]))


def _dlt(cameras, xy: np.ndarray, weights: np.ndarray, subsets: list[tuple]) -> np.ndarray:
    """``(P, 3)``: per view subset (of one size), the point whose projections best meet
    normalised ``xy (V, 2)`` in its views, rows weighted by ``weights``: the smallest singular
    vector of the stacked DLT rows (NaN at infinity)."""
    rows = []
    for subset in subsets:
        rows.append([])
        for v in subset:
            P = np.hstack([cameras[v].R, cameras[v].t[:, None]])
            x, y = xy[v]
            rows[-1] += [weights[v] * (x * P[2] - P[0]), weights[v] * (y * P[2] - P[1])]
    _, _, vt = np.linalg.svd(np.asarray(rows))
    h = vt[:, -1]
    with np.errstate(divide="ignore", invalid="ignore"):
        points = h[:, :3] / h[:, 3:]
    return np.where(np.abs(h[:, 3:]) > 1e-12, points, np.nan)
