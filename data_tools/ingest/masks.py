"""Foreground masks by background subtraction with a shadow-aware colour model.

A pixel is compared with the background plate as in Horprasert, Harwood and Davis (ICCV 1999
FRAME-RATE workshop): its colour is split into a brightness distortion ``a`` (the scale that
brings the plate's colour closest to it) and a chromaticity distortion (what is left). A shadow
darkens the plate without changing its colour (``a < 1``, small chromaticity distortion), so it
stays background; a subject changes the colour or is much darker or brighter. Thresholds are in
units of the per-pixel noise measured from the background, so they carry across cameras.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from data_tools.errors import CaptureError
from data_tools.ingest.background import Background


@dataclass(frozen=True)
class MaskOptions:
    """Attributes:
    threshold: colour change, in noise standard deviations, above which a pixel is foreground.
    shadow_min: darkest brightness ratio still taken for a shadow on the background.
    misalignment: residual misregistration of the (aligned) plate, pixels: edges of the room
        get that much more tolerance.
    keep_ratio: connected components smaller than this share of the largest are dropped.
    fill_holes: fill holes enclosed by the foreground (a subject has no see-through holes at
        camera distance; set False for subjects that do).
    """

    threshold: float = 5.0
    shadow_min: float = 0.6
    misalignment: float = 0.1
    keep_ratio: float = 0.1
    fill_holes: bool = True

    def __post_init__(self):
        for name, low, high, unit in _RANGES:
            value = getattr(self, name)
            if isinstance(value, bool) or not low <= value <= high:
                raise CaptureError(f"{name} {value!r}: expected {unit} from {low:g} to {high:g}")


# (field, lowest, highest, what it is): every number of the options, finite and in range (a
# threshold under half a standard deviation takes the noise for the subject)
_RANGES = (
    ("threshold", 0.5, 100.0, "noise standard deviations"),
    ("shadow_min", 0.0, 1.0, "a brightness ratio"),
    ("misalignment", 0.0, 10.0, "pixels"),
    ("keep_ratio", 0.0, 1.0, "a share of the largest component"),
)


def foreground_mask(
    image: np.ndarray, background: Background, options: MaskOptions = MaskOptions()
) -> np.ndarray:
    """``(H, W) bool`` foreground of an ``(H, W, 3) uint8`` image against ``background``."""
    raw = colour_change(image, background, options) > options.threshold
    return clean_mask(raw, options)


def colour_change(
    image: np.ndarray, background: Background, options: MaskOptions = MaskOptions()
) -> np.ndarray:
    """``(H, W) float32`` change in noise units, with shadows on the background scored as none."""
    pixel = image.astype(np.float32)
    plate = background.plate
    norm2 = np.maximum(np.einsum("ijk,ijk->ij", plate, plate), 1.0)
    brightness = np.einsum("ijk,ijk->ij", pixel, plate) / norm2
    chroma = np.linalg.norm(pixel - brightness[..., None] * plate, axis=2)
    tolerance = np.sqrt(background.noise**2 + (options.misalignment * _gradient(plate)) ** 2)
    shadow = (brightness >= options.shadow_min) & (brightness <= 1.0)
    brightness_change = np.abs(1.0 - brightness) * np.sqrt(norm2)
    change = np.where(shadow, chroma, np.hypot(chroma, brightness_change))
    return change / tolerance


def clean_mask(raw: np.ndarray, options: MaskOptions = MaskOptions()) -> np.ndarray:
    """Morphological open/close sized to the image, small components dropped, holes filled."""
    size = _kernel_size(raw.shape)
    kernel = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (size, size))
    mask = cv2.morphologyEx(raw.astype(np.uint8), cv2.MORPH_OPEN, kernel)
    mask = cv2.morphologyEx(mask, cv2.MORPH_CLOSE, kernel)
    count, labels, stats, _ = cv2.connectedComponentsWithStats(mask, connectivity=8)
    if count <= 1:
        return np.zeros(raw.shape, bool)
    areas = stats[1:, cv2.CC_STAT_AREA]
    keep = np.flatnonzero(areas >= options.keep_ratio * areas.max()) + 1
    mask = np.isin(labels, keep)
    return _fill_holes(mask) if options.fill_holes else mask


def _fill_holes(mask: np.ndarray) -> np.ndarray:
    """The mask with every background region not connected to the image border filled."""
    padded = np.pad(mask.astype(np.uint8), 1)
    flood = padded.copy()
    cv2.floodFill(flood, None, (0, 0), 2)
    return (flood != 2)[1:-1, 1:-1]


def _gradient(plate: np.ndarray) -> np.ndarray:
    """Colour gradient magnitude of the plate, grey levels per pixel."""
    gx = cv2.Sobel(plate, cv2.CV_32F, 1, 0, ksize=3) / 8
    gy = cv2.Sobel(plate, cv2.CV_32F, 0, 1, ksize=3) / 8
    return np.sqrt((gx**2 + gy**2).sum(axis=2))


def _kernel_size(shape: tuple[int, int]) -> int:
    """An odd kernel of about 1/250 of the image diagonal, 3 pixels at least."""
    size = max(3, round(np.hypot(*shape) / 250))
    return size | 1
