"""The rim rays of a frame's silhouettes: the lines of sight through each mask's outline.

Where the subject runs off an image, the mask's outline follows the image's border there: no
line of sight through it grazes the body, so those pixels are no rim and are left out."""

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
    subject); lens distortion is respected (:meth:`Camera.pixel_rays`). Outline pixels on the
    image's border are left out."""
    origins, directions = [], []
    for cam, mask in zip(cameras, masks):
        outlines, _ = cv2.findContours(mask.astype(np.uint8), cv2.RETR_LIST, cv2.CHAIN_APPROX_NONE)
        if not outlines:
            continue
        step = max(1, round(spacing * cam.focal / np.linalg.norm(centre - cam.centre)))
        pixels = np.vstack([outline.reshape(-1, 2) for outline in outlines])
        pixels = pixels[~_on_border(pixels, mask.shape)][::step]
        if not len(pixels):
            continue
        directions.append(cam.pixel_rays(pixels.astype(np.float64)))
        origins.append(np.broadcast_to(cam.centre, directions[-1].shape))
    if not origins:
        return np.zeros((0, 3)), np.zeros((0, 3))
    return np.vstack(origins), np.vstack(directions)


def _on_border(pixels: np.ndarray, shape: tuple[int, int]) -> np.ndarray:
    """``(N,) bool``: which ``(N, 2)`` pixels (x, y) lie on the border of an image of
    ``shape`` (H, W)."""
    x, y = pixels[:, 0], pixels[:, 1]
    return (x == 0) | (y == 0) | (x == shape[1] - 1) | (y == shape[0] - 1)


def border_sides(mask: np.ndarray) -> list[str]:
    """The sides of the image (``top``, ``bottom``, ``left``, ``right``) where ``mask``
    (``(H, W) bool``) has foreground on the border: the subject runs off the image there."""
    edges = {"top": mask[0], "bottom": mask[-1], "left": mask[:, 0], "right": mask[:, -1]}
    return [side for side, edge in edges.items() if edge.any()]
