"""Small, checked access to OpenCV FileStorage files (yml/xml), shared by the readers."""

from __future__ import annotations

from contextlib import contextmanager
from pathlib import Path

import cv2
import numpy as np

from recon.calibration.common import exception_summary
from recon.errors import CalibrationError


@contextmanager
def open_storage(path: Path, mode: int = cv2.FILE_STORAGE_READ):
    """Open a FileStorage, raising :class:`CalibrationError` naming the file on failure."""
    path = Path(path)
    if mode == cv2.FILE_STORAGE_READ and not path.is_file():
        raise CalibrationError(f"{path}: calibration file not found")
    try:
        fs = cv2.FileStorage(str(path), mode)
    except cv2.error as exc:
        reason = exception_summary(exc)
        raise CalibrationError(
            f"{path}: not a readable OpenCV FileStorage file ({reason})"
        ) from None
    if not fs.isOpened():
        raise CalibrationError(f"{path}: not a readable OpenCV FileStorage file")
    try:
        yield fs
    finally:
        fs.release()


def read_matrix(fs, path: Path, key: str, sizes: tuple[int, ...], required: bool = True):
    """Read matrix ``key`` as a flat ``float64`` array whose size is one of ``sizes``."""
    node = fs.getNode(key)
    if node.empty() or node.isNone():
        if required:
            raise CalibrationError(f"{path}: missing entry {key!r}")
        return None
    mat = node.mat()
    if mat is None:
        raise CalibrationError(f"{path}: entry {key!r} is not a matrix")
    flat = np.asarray(mat, dtype=np.float64).ravel()
    if flat.size not in sizes:
        raise CalibrationError(f"{path}: entry {key!r} has {flat.size} values, expected {sizes}")
    return flat


def read_int(fs, key: str) -> int | None:
    node = fs.getNode(key)
    if node.empty() or node.isNone():
        return None
    return int(node.real())


def read_names(fs, path: Path) -> list[str]:
    node = fs.getNode("names")
    if node.empty() or not node.isSeq():
        raise CalibrationError(f"{path}: missing the list 'names' of cameras")
    names = [node.at(i).string() for i in range(node.size())]
    if not all(names) or len(set(names)) != len(names):
        raise CalibrationError(f"{path}: 'names' must hold distinct, non-empty camera names")
    return names
