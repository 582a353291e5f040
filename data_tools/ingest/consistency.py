"""Multi-view consistency of masks: drop foreground that no other camera agrees with.

Background subtraction finds every change in a view, also a prop moved in after the background
was filmed (in the uu recording, a checkerboard seen by one camera). The visual hull carves
such regions away, so a mask component that hardly overlaps the hull's re-projection is not
the subject in 3D; removing it makes the masks consistent with one another.
"""

from __future__ import annotations

from collections.abc import Sequence

import cv2
import numpy as np

from recon.camera import Camera
from recon.errors import ReconError
from recon.metrics import raycasting_scene, render_silhouette
from recon.visual_hull import HullOptions, visual_hull

MIN_CAMERAS = 3  # with two views every component is "consistent" with the other view's cone


def consistent_masks(
    cameras: Sequence[Camera],
    masks: Sequence[np.ndarray],
    min_support: float = 0.5,
    pixels_per_voxel: float = 6.0,
) -> list[np.ndarray]:
    """The masks without the components of which less than ``min_support`` re-projects onto
    the visual hull of all the masks (computed coarsely: ``pixels_per_voxel``).

    Masks are returned unchanged for fewer than ``MIN_CAMERAS`` cameras or an empty hull.
    """
    if len(cameras) < MIN_CAMERAS:
        return list(masks)
    try:
        hull = visual_hull(cameras, masks, HullOptions(pixels_per_voxel=pixels_per_voxel))
    except ReconError:
        return list(masks)
    scene = raycasting_scene(hull.mesh)
    size = max(3, round(pixels_per_voxel)) | 1
    kernel = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (size, size))
    cleaned = []
    for cam, mask in zip(cameras, masks):
        support = cv2.dilate(render_silhouette(scene, cam).astype(np.uint8), kernel) > 0
        cleaned.append(_supported(mask, support, min_support))
    return cleaned


def _supported(mask: np.ndarray, support: np.ndarray, min_support: float) -> np.ndarray:
    count, labels = cv2.connectedComponents(mask.astype(np.uint8), connectivity=8)
    if count <= 2:
        return mask
    area = np.bincount(labels.ravel(), minlength=count)
    overlap = np.bincount(labels.ravel(), weights=support.ravel(), minlength=count)
    keep = overlap >= min_support * area
    keep[0] = False
    return keep[labels]
