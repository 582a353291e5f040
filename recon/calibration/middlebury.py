"""Middlebury multi-view stereo ``*_par.txt``: ``name k11..k33 r11..r33 t1 t2 t3`` per view."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from checks.files import inside, read_text
from recon.calibration.common import checked_camera, distinct, image_size
from recon.camera import Camera
from recon.errors import CalibrationError


def read_middlebury_par(path: Path) -> list[Camera]:
    """Read a Middlebury ``*_par.txt``; each camera is named after its image without extension.

    The image size is read from the image files beside the parameter file.
    """
    path = Path(path)
    text = read_text(path, "calibration", CalibrationError, "calibration file")
    lines = [line.split() for line in text.splitlines() if line.strip()]
    if not lines or len(lines[0]) != 1 or not _is_count(lines[0][0]):
        raise CalibrationError(f"{path}: first line must be the number of views (at least 1)")
    count, rows = int(lines[0][0]), lines[1:]
    if len(rows) != count:
        raise CalibrationError(f"{path}: header says {count} views but {len(rows)} lines follow")
    cameras = []
    for number, row in enumerate(rows, start=2):
        if len(row) != 22:
            raise CalibrationError(f"{path}:{number}: expected a name and 21 numbers")
        try:
            values = np.array(row[1:], dtype=np.float64)
        except ValueError:
            raise CalibrationError(f"{path}:{number}: non-numeric camera parameter") from None
        where = f"{path}:{number}: image {row[0]!r}"
        width, height = image_size(inside(path.parent, row[0], CalibrationError, where, False))
        K, R, t = values[:9].reshape(3, 3), values[9:18].reshape(3, 3), values[18:]
        cameras.append(checked_camera(path, Path(row[0]).stem, K, None, R, t, width, height))
    return distinct(path, cameras)


def _is_count(word: str) -> bool:
    return word.isascii() and word.isdigit() and int(word) >= 1
