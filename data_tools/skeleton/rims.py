"""The rim rays of a frame's silhouettes: the lines of sight through each mask's outline."""

from __future__ import annotations

import cv2
import numpy as np

from recon.camera import Camera


def rim_rays(
    cameras: list[Camera], masks: list[np.ndarray], centre: np.ndarray, spacing: float
) -> tuple[np.ndarray, np.ndarray]:
    """Origins and unit directions (``(N, 3) float64`` each, metres, world) of the rays through
    the outlines (outer and of holes) of ``masks`` (``(H, W) bool``, one per camera), every
    few pixels so that they pass about ``spacing`` metres apart at ``centre`` (``(3,)``, the
    subject); lens distortion is respected (:meth:`Camera.pixel_rays`)."""
    origins, directions = [], []
    for cam, mask in zip(cameras, masks):
        outlines, _ = cv2.findContours(mask.astype(np.uint8), cv2.RETR_LIST, cv2.CHAIN_APPROX_NONE)
        if not outlines:
            continue
        step = max(1, round(spacing * cam.focal / np.linalg.norm(centre - cam.centre)))
        pixels = np.vstack([outline.reshape(-1, 2) for outline in outlines])[::step]
        directions.append(cam.pixel_rays(pixels.astype(np.float64)))
        origins.append(np.broadcast_to(cam.centre, directions[-1].shape))
    if not origins:
        return np.zeros((0, 3)), np.zeros((0, 3))
    return np.vstack(origins), np.vstack(directions)
