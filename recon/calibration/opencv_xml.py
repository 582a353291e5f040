"""Single-camera OpenCV FileStorage calibration (``camera_matrix``, ``distortion_coefficients``,
``rotation_vectors``, ``translation_vectors``), as written by ``cv2.calibrateCamera`` scripts."""

from __future__ import annotations

from pathlib import Path

import cv2

from recon.calibration.common import checked_camera
from recon.calibration.filestorage import open_storage, read_matrix
from recon.camera import Camera
from recon.errors import CalibrationError

# Each entry and the other names it goes by in calibration scripts.
_KEYS = {
    "camera_matrix": ("camera_matrix", "CameraMatrix", "K"),
    "distortion": ("distortion_coefficients", "DistortionCoeffs", "dist_coeffs"),
    "rvec": ("rotation_vectors", "Rotation", "rvec"),
    "tvec": ("translation_vectors", "Translation", "tvec"),
}


def read_opencv_xml(
    path: Path, name: str, width: int, height: int, units_per_metre: float = 1000.0
) -> Camera:
    """Read one camera; the translation is divided by ``units_per_metre`` (default: millimetres).

    Entry names as written by ``cv2.calibrateCamera`` scripts (``camera_matrix``,
    ``distortion_coefficients``, ``rotation_vectors``, ``translation_vectors``) or their
    CamelCase variants (``CameraMatrix``, ``DistortionCoeffs``, ``Rotation``, ``Translation``).
    The file stores no image size, so ``width`` and ``height`` (pixels) are given by the caller.
    """
    path = Path(path)
    with open_storage(path) as fs:
        K = _read_any(fs, path, "camera_matrix", (9,)).reshape(3, 3)
        dist = _read_any(fs, path, "distortion", (4, 5, 8))
        rvec = _read_any(fs, path, "rvec", (3,))
        tvec = _read_any(fs, path, "tvec", (3,))
    R = cv2.Rodrigues(rvec)[0]
    return checked_camera(path, name, K, dist, R, tvec / units_per_metre, width, height)


def _read_any(fs, path: Path, entry: str, sizes: tuple[int, ...]):
    for key in _KEYS[entry]:
        value = read_matrix(fs, path, key, sizes, required=False)
        if value is not None:
            return value
    raise CalibrationError(f"{path}: missing entry {_KEYS[entry][0]!r} (or {_KEYS[entry][1]!r})")
