"""The picture of a skeleton projected into every camera: one tile per view, side by side."""

from __future__ import annotations

import cv2
import numpy as np

from recon.camera import Camera
from tracking.skeleton import Skeleton

_TILE_HEIGHT = 360  # pixels
_LEFT, _RIGHT, _MIDDLE = (40, 200, 255), (255, 80, 60), (255, 255, 255)  # RGB


def overlay_mosaic(
    skeleton: Skeleton,
    cameras: list[Camera],
    images: list[np.ndarray],
    marks: list[np.ndarray] | None = None,
) -> np.ndarray:
    """``(H, W, 3) uint8`` RGB: each image with the skeleton's bones drawn (the subject's left
    orange, right blue, the middle white) and, given, ``marks`` (``(K, 2)`` pixels per view, a
    detector's keypoints) as small green crosses; the camera's name in the corner."""
    tiles = []
    for v, (cam, image) in enumerate(zip(cameras, images)):
        scale = _TILE_HEIGHT / image.shape[0]
        tile = cv2.resize(image, None, fx=scale, fy=scale, interpolation=cv2.INTER_AREA)
        uv, _ = cam.project(skeleton.positions)
        for (a, b), colour in zip(skeleton.bones, _colours(skeleton)):
            if np.isfinite(uv[[a, b]]).all():
                p, q = ((uv[[a, b]] + 0.5) * scale).round().astype(int)
                cv2.line(tile, tuple(p), tuple(q), colour, 2, cv2.LINE_AA)
        if marks is not None:
            for point in marks[v][np.isfinite(marks[v]).all(axis=1)]:
                x, y = ((point + 0.5) * scale).round().astype(int)
                cv2.drawMarker(tile, (x, y), (60, 255, 60), cv2.MARKER_CROSS, 7, 1)
        cv2.putText(tile, cam.name, (6, 20), cv2.FONT_HERSHEY_SIMPLEX, 0.6, (255, 255, 0), 2)
        tiles.append(tile)
    return np.hstack(tiles)


def _colours(skeleton: Skeleton) -> list[tuple[int, int, int]]:
    names = [skeleton.names[child] for _, child in skeleton.bones]
    return [
        _LEFT if n.startswith("l_") else _RIGHT if n.startswith("r_") else _MIDDLE for n in names
    ]
