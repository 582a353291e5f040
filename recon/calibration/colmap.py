"""COLMAP sparse models: read (text or binary, through pycolmap) and write (text).

COLMAP puts the centre of the top-left pixel at (0.5, 0.5); mvcap, like OpenCV, at (0, 0). The
principal point is shifted by half a pixel on the way in and out.
"""

from __future__ import annotations

import signal
import threading
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from checks.files import read_bytes, regular_file
from recon.calibration.common import checked_camera, distinct, exception_summary
from recon.camera import Camera
from recon.errors import CalibrationError

IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg")

# COLMAP model -> (fx, fy, cx, cy, distortion) from its parameter vector.
_MODELS = {
    "SIMPLE_PINHOLE": lambda p: (p[0], p[0], p[1], p[2], []),
    "PINHOLE": lambda p: (p[0], p[1], p[2], p[3], []),
    "SIMPLE_RADIAL": lambda p: (p[0], p[0], p[1], p[2], [p[3], 0, 0, 0]),
    "RADIAL": lambda p: (p[0], p[0], p[1], p[2], [p[3], p[4], 0, 0]),
    "OPENCV": lambda p: (p[0], p[1], p[2], p[3], p[4:8]),
    "FULL_OPENCV": lambda p: (p[0], p[1], p[2], p[3], p[4:12]),
}
_MODEL_SIZES = {
    "SIMPLE_PINHOLE": 3,
    "PINHOLE": 4,
    "SIMPLE_RADIAL": 4,
    "RADIAL": 5,
    "OPENCV": 8,
    "FULL_OPENCV": 12,
}


def camera_name(image_name: str) -> str:
    """The camera name of a COLMAP image NAME: the name without an image extension."""
    path = Path(image_name)
    return path.with_suffix("").as_posix() if path.suffix.lower() in IMAGE_SUFFIXES else image_name


def load_pycolmap():
    """pycolmap, imported without the SIGTERM handler its import installs (glog's: it prints a
    native stack dump and ends the process before the program can end cleanly). The handler
    before the import is put back where Python can set one, in the main thread."""
    previous = signal.getsignal(signal.SIGTERM)
    import pycolmap

    if previous is not None and threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGTERM, previous)
    return pycolmap


def read_colmap(model_dir: Path) -> list[Camera]:
    """Read every posed image of a COLMAP model as a camera, sorted by name."""
    pycolmap = load_pycolmap()

    model_dir = Path(model_dir)
    if not model_dir.is_dir():
        raise CalibrationError(f"{model_dir}: COLMAP model directory not found")
    for path in sorted(model_dir.glob("*.txt")):  # pycolmap reads them itself
        regular_file(path, "model", CalibrationError, "COLMAP model file")
    _check_binary_counts(model_dir)
    try:
        reconstruction = pycolmap.Reconstruction(str(model_dir))
        images = [image for image in reconstruction.images.values() if image.has_pose]
        cameras = [_camera_of_image(model_dir, reconstruction, image) for image in images]
    except CalibrationError:
        raise
    except Exception as exc:  # pycolmap raises plain ValueError/RuntimeError with C++ context
        raise CalibrationError(
            f"{model_dir}: not a readable COLMAP model ({exception_summary(exc)})"
        ) from None
    if not cameras:
        raise CalibrationError(f"{model_dir}: the COLMAP model holds no posed images")
    return sorted(distinct(model_dir, cameras), key=lambda cam: cam.name)


def _check_binary_counts(model_dir: Path) -> None:
    """Refuse a ``*.bin`` whose record counts the file cannot hold.

    pycolmap loops over those counts without checking them against the file, so a corrupt one
    hangs it. Checked: the leading count of every file (a record takes at least a byte) and the
    per-record counts of ``images.bin`` (2D points) and ``points3D.bin`` (track).
    """
    for path in sorted(model_dir.glob("*.bin")):
        data = read_bytes(path, "model", CalibrationError, "COLMAP model file")
        walk = _BINARY_RECORDS.get(path.name)
        if len(data) < 8 or _u64(data, 0) > len(data) - 8 or (walk and not walk(data)):
            raise CalibrationError(f"{path}: not a COLMAP binary file (corrupt record count)")


def _u64(data: bytes, offset: int) -> int:
    return int.from_bytes(data[offset : offset + 8], "little")


def _records_fit(data: bytes, skip_head: Callable[[bytes, int], int], item: int) -> bool:
    """Whether each record, ``skip_head(data, at)`` bytes then a uint64 count of ``item``-byte
    entries, lies inside ``data``."""
    at = 8
    for _ in range(_u64(data, 0)):
        at += skip_head(data, at)
        if at + 8 > len(data):
            return False
        at += 8 + item * _u64(data, at)
        if at > len(data):
            return False
    return True


def _image_head(data: bytes, at: int) -> int:
    """id, quaternion, translation, camera id (64 bytes), then the NUL-terminated name."""
    end = data.find(b"\0", at + 64)
    return (end + 1 - at) if end >= 0 else len(data)


_BINARY_RECORDS = {
    "images.bin": lambda data: _records_fit(data, _image_head, 24),  # x, y, point id
    "points3D.bin": lambda data: _records_fit(data, lambda d, a: 43, 8),  # id, xyz, rgb, error
}


def write_colmap_text(cameras: Sequence[Camera], model_dir: Path) -> None:
    """Write ``cameras.txt``, ``images.txt`` and an empty ``points3D.txt`` (one camera per image).

    The model is PINHOLE without distortion, OPENCV when only k1, k2, p1, p2 are used, else
    FULL_OPENCV. Image NAMEs are the camera names.
    """
    model_dir = Path(model_dir)
    model_dir.mkdir(parents=True, exist_ok=True)
    cam_lines, image_lines = (
        ["# CAMERA_ID MODEL WIDTH HEIGHT PARAMS[]"],
        ["# IMAGE_ID QW QX QY QZ TX TY TZ CAMERA_ID NAME", "# POINTS2D[] as (X, Y, POINT3D_ID)"],
    )
    for index, cam in enumerate(cameras, start=1):
        model, params = _colmap_params(cam)
        cam_lines.append(
            " ".join([str(index), model, str(cam.width), str(cam.height), *map(repr, params)])
        )
        qx, qy, qz, qw = Rotation.from_matrix(cam.R).as_quat()
        pose = [qw, qx, qy, qz, *cam.t]
        image_lines += [
            " ".join([str(index), *(repr(float(v)) for v in pose), str(index), cam.name]),
            "",
        ]
    (model_dir / "cameras.txt").write_text("\n".join(cam_lines) + "\n")
    (model_dir / "images.txt").write_text("\n".join(image_lines) + "\n")
    (model_dir / "points3D.txt").write_text("# POINT3D_ID X Y Z R G B ERROR TRACK[]\n")


def _camera_of_image(model_dir: Path, reconstruction, image) -> Camera:
    cam = reconstruction.cameras[image.camera_id]
    model = cam.model.name
    params = np.asarray(cam.params, dtype=np.float64)
    if model not in _MODELS:
        raise CalibrationError(
            f"{model_dir}: camera model {model} is not supported (use one of {', '.join(_MODELS)})"
        )
    if params.size != _MODEL_SIZES[model]:
        raise CalibrationError(f"{model_dir}: {model} camera has {params.size} parameters")
    fx, fy, cx, cy, dist = _MODELS[model](params)
    K = np.array([[fx, 0.0, cx - 0.5], [0.0, fy, cy - 0.5], [0.0, 0.0, 1.0]])
    pose = image.cam_from_world() if callable(image.cam_from_world) else image.cam_from_world
    R, t = pose.rotation.matrix(), np.asarray(pose.translation)
    return checked_camera(model_dir, camera_name(image.name), K, dist, R, t, cam.width, cam.height)


def _colmap_params(cam: Camera) -> tuple[str, list[float]]:
    (fx, _, cx), (_, fy, cy) = cam.K[0], cam.K[1]
    if cam.K[0, 1] != 0:
        raise CalibrationError(f"camera {cam.name!r}: COLMAP cannot store a skewed K")
    base = [float(fx), float(fy), float(cx) + 0.5, float(cy) + 0.5]
    if not cam.is_distorted:
        return "PINHOLE", base
    if not cam.dist[4:].any():
        return "OPENCV", base + [float(v) for v in cam.dist[:4]]
    return "FULL_OPENCV", base + [float(v) for v in cam.dist]
