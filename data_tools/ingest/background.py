"""Background models: a median plate and the per-pixel noise that sets the mask threshold."""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

NOISE_FLOOR = 1.0  # grey levels: quantisation and compression never leave less


@dataclass(frozen=True)
class Background:
    """A background plate and its noise.

    Attributes:
        plate: ``(H, W, 3) float32`` RGB, 0-255.
        noise: ``(H, W) float32`` standard deviation of a pixel's colour over time, grey levels.
    """

    plate: np.ndarray
    noise: np.ndarray


def background_from_frames(frames: np.ndarray) -> Background:
    """Median plate and robust temporal noise (1.4826 MAD) of ``(T, H, W, 3)`` frames of the empty
    scene. With a single frame the noise is estimated from the plate itself."""
    frames = np.asarray(frames)
    if len(frames) < 3:
        return background_from_plate(np.median(frames, axis=0))
    plate = _lower_median(frames)
    deviation = np.abs(frames.astype(np.int16) - plate.astype(np.int16))
    mad = _lower_median(deviation).max(axis=2).astype(np.float32)
    noise = cv2.GaussianBlur(1.4826 * mad, (0, 0), 2.0)
    return Background(plate.astype(np.float32), np.maximum(noise, NOISE_FLOOR))


def _lower_median(values: np.ndarray) -> np.ndarray:
    """Median along axis 0 by partial sort in the input's own integer type (fast for video)."""
    k = (len(values) - 1) // 2
    return np.partition(values, k, axis=0)[k]


def background_from_plate(plate: np.ndarray) -> Background:
    """A single plate: the noise is the robust spread of its fine-scale residual, one value for
    the whole image (a still photograph carries no temporal information)."""
    plate = np.asarray(plate, dtype=np.float32)
    grey = plate.mean(axis=2)
    residual = grey - cv2.GaussianBlur(grey, (0, 0), 1.0)
    sigma = 1.4826 * np.median(np.abs(residual - np.median(residual))) * 1.6
    return Background(plate, np.full(grey.shape, max(float(sigma), NOISE_FLOOR), np.float32))


def align_background(background: Background, frames: np.ndarray) -> tuple[Background, np.ndarray]:
    """Shift the plate (sub-pixel translation) onto the camera's view in ``frames``.

    A camera nudged between the background and the take leaves every edge of the room in the
    difference image. The median of the take's frames keeps the room (the subject moves or
    covers little of it); phase correlation against the plate gives the shift.

    Returns the aligned background and the shift ``(dx, dy)`` in pixels.
    """
    reference = np.median(np.asarray(frames, dtype=np.float32), axis=0).mean(axis=2)
    (dx, dy), _ = cv2.phaseCorrelate(background.plate.mean(axis=2), reference)
    if abs(dx) < 0.05 and abs(dy) < 0.05:
        return background, np.zeros(2)
    shift = np.float32([[1, 0, dx], [0, 1, dy]])
    size = background.plate.shape[1::-1]
    plate = cv2.warpAffine(
        background.plate, shift, size, flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE
    )
    noise = cv2.warpAffine(background.noise, shift, size, borderMode=cv2.BORDER_REPLICATE)
    return Background(plate, noise), np.array([dx, dy])
