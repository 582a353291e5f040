"""Middlebury multi-view stereo rings (dinoSparseRing, templeSparseRing): cameras, images, masks,
and the same laid out as a one-frame capture (`mvcap import-middlebury`).

The objects stand on a black background and no masks are supplied, so silhouettes come from a
grey-level threshold followed by a morphological opening (drops specks of background noise)
and closing (fills pin holes in the object).
"""

from __future__ import annotations

from pathlib import Path
from typing import NamedTuple

import cv2
import numpy as np

from data_tools.errors import CaptureError
from data_tools.files.images import read_image, write_image
from recon.calibration import read_middlebury_par, write_colmap_text
from recon.camera import Camera
from recon.errors import CalibrationError

_KERNEL = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (5, 5))
FRAME = "000000"


class MiddleburyRing(NamedTuple):
    """One ring: ``cameras``, ``images`` (``(H, W, 3) uint8`` RGB) and ``silhouettes``
    (``(H, W) bool``), in the order of the ``*_par.txt`` file."""

    cameras: list[Camera]
    images: list[np.ndarray]
    silhouettes: list[np.ndarray]


def load_middlebury(ring_dir: Path, threshold: float | None = None) -> MiddleburyRing:
    """Load a ring directory holding one ``*_par.txt`` and its PNG images.

    Args:
        ring_dir: e.g. ``../shared/data/middlebury/dinoSparseRing``.
        threshold: grey level (0-255) above which a pixel is foreground; ``None`` picks it
            from the images with :func:`background_threshold`.
    """
    ring_dir = Path(ring_dir)
    pars = sorted(ring_dir.glob("*_par.txt"))
    if len(pars) != 1:
        raise CaptureError(f"{ring_dir}: expected one *_par.txt, found {len(pars)}")
    try:
        cameras = read_middlebury_par(pars[0])
    except CalibrationError as exc:
        raise CaptureError(str(exc)) from None
    images = [_read_rgb(ring_dir / f"{cam.name}.png") for cam in cameras]
    greys = [cv2.cvtColor(image, cv2.COLOR_RGB2GRAY) for image in images]
    level = background_threshold(greys) if threshold is None else float(threshold)
    return MiddleburyRing(cameras, images, [silhouette_mask(g, level) for g in greys])


def silhouette_mask(grey: np.ndarray, threshold: float) -> np.ndarray:
    """``(H, W) bool``: ``grey > threshold``, opened then closed with a 5x5 disc."""
    mask = (grey > threshold).astype(np.uint8)
    mask = cv2.morphologyEx(mask, cv2.MORPH_OPEN, _KERNEL)
    return cv2.morphologyEx(mask, cv2.MORPH_CLOSE, _KERNEL).astype(bool)


def background_threshold(greys: list[np.ndarray], border: int = 8, share: float = 0.999) -> float:
    """Grey threshold (0-255) above the background, read off the image borders.

    The objects sit in the middle of the frame, so a ``border``-pixel frame around each image is
    background: black cloth with some folds and sensor noise. The threshold is the grey level
    below which ``share`` of those pixels fall, per image; the median over the images ignores
    the few views where the object reaches the border. The opening in :func:`silhouette_mask`
    removes the isolated background pixels above it.
    """
    levels = []
    for grey in greys:
        frame = np.ones(grey.shape, dtype=bool)
        frame[border:-border, border:-border] = False
        levels.append(np.quantile(grey[frame], share))
    return float(np.median(levels))


def _read_rgb(path: Path) -> np.ndarray:
    image = read_image(path, what="missing or unreadable image")
    return cv2.cvtColor(image, cv2.COLOR_BGR2RGB)


def import_middlebury(ring_dir: Path, out: Path, threshold: float | None = None) -> list[str]:
    """Lay a ring out as a one-frame capture in ``out`` (an empty folder); the camera names.

    Each view becomes a camera with frame ``000000``: ``images/<cam>/000000.png``, its
    silhouette as ``masks/<cam>/000000.png`` (see :func:`load_middlebury`) and the calibration
    as COLMAP text in ``calibration/``.
    """
    ring = load_middlebury(ring_dir, threshold)
    out = Path(out)
    for cam, image, silhouette in zip(ring.cameras, ring.images, ring.silhouettes):
        write_image(out / "images" / cam.name / f"{FRAME}.png", image)
        write_image(out / "masks" / cam.name / f"{FRAME}.png", silhouette.astype(np.uint8) * 255)
    write_colmap_text(ring.cameras, out / "calibration")
    return [cam.name for cam in ring.cameras]
