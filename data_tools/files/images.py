"""Image files: read as their pixels are stored, written atomically.

One rule for every reader (capture images and masks, background plates, imported views): the
pixels as stored, EXIF orientation ignored (OpenCV's ``IMREAD_IGNORE_ORIENTATION``), as the
calibration describes the sensor's pixel grid and the size check (:mod:`recon.calibration.
common`) reads the stored size. A JPEG a phone tagged "rotate 90" is therefore used unrotated.
"""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from checks.files import read_bytes
from data_tools.errors import CaptureError
from data_tools.files.atomic import write_bytes


def read_image(path: Path, grey: bool = False, what: str = "unreadable or truncated image"):
    """``(H, W, 3) uint8`` in OpenCV's BGR order (``grey``: ``(H, W) uint8``), the pixels as
    stored; a :class:`CaptureError` saying ``what`` when the file cannot be decoded."""
    path = Path(path)
    data = np.frombuffer(read_bytes(path, "image", CaptureError, "image"), dtype=np.uint8)
    flags = (cv2.IMREAD_GRAYSCALE if grey else cv2.IMREAD_COLOR) | cv2.IMREAD_IGNORE_ORIENTATION
    image = cv2.imdecode(data, flags) if data.size else None
    if image is None:
        raise CaptureError(f"{path}: {what}")
    return image


def write_image(path: Path, image: np.ndarray, rgb: bool = True) -> None:
    """Write a PNG/JPEG through a temporary file and a rename; ``rgb`` images are converted to
    OpenCV's BGR order first. Parent folders are created."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    if rgb and image.ndim == 3:
        image = cv2.cvtColor(image, cv2.COLOR_RGB2BGR)
    params = [cv2.IMWRITE_PNG_COMPRESSION, 3] if path.suffix.lower() == ".png" else []
    ok, data = cv2.imencode(path.suffix, image, params)
    if not ok:
        raise OSError(f"{path}: cannot encode image")
    write_bytes(path, data.tobytes())
