"""Image files written atomically."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from data_tools.files.atomic import write_bytes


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
