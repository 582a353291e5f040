"""Helpers shared by the calibration readers."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from checks.files import regular_file
from recon.camera import Camera
from recon.errors import CalibrationError


def checked_camera(source: Path, name: str, K, dist, R, t, width: int, height: int) -> Camera:
    """Build a :class:`Camera`, prefixing any validation error with the file it came from."""
    try:
        return Camera(name, np.asarray(K), dist, np.asarray(R), t, width, height)
    except CalibrationError as exc:
        raise CalibrationError(f"{source}: {exc}") from None


def distinct(source: Path, cameras: list[Camera]) -> list[Camera]:
    """``cameras``, refused in one line when two share a name (a view listed twice)."""
    seen = set()
    for cam in cameras:
        if cam.name in seen:
            raise CalibrationError(f"{source}: camera {cam.name!r} is listed more than once")
        seen.add(cam.name)
    return cameras


def image_size(path: Path) -> tuple[int, int]:
    """``(width, height)`` of an image file, read from its header only."""
    from PIL import Image, UnidentifiedImageError

    regular_file(path, "image", CalibrationError, "image")
    try:
        with Image.open(path) as image:
            return image.size
    except (OSError, UnidentifiedImageError) as exc:
        raise CalibrationError(f"{path}: cannot read the image size ({exc})") from None


def exception_summary(exc: Exception) -> str:
    """The last non-empty line of an exception from C++ bindings (they carry long context)."""
    lines = [line.strip() for line in str(exc).splitlines() if line.strip()]
    return lines[-1] if lines else type(exc).__name__
