"""Pose2Sim / Anipose TOML calibration: one table per camera with ``name``, ``size`` ([width,
height], pixels), ``matrix`` (K), ``distortions`` (k1, k2, p1, p2), ``rotation`` (Rodrigues) and
``translation`` (metres), world to camera in OpenCV's convention; a ``metadata`` table."""

from __future__ import annotations

import sys
from pathlib import Path

import cv2
import numpy as np

from checks.files import read_text
from recon.calibration.common import checked_camera, distinct
from recon.camera import Camera
from recon.errors import CalibrationError

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

_KEYS = ("size", "matrix", "distortions", "rotation", "translation")


def read_pose2sim_toml(path: Path) -> list[Camera]:
    """Every camera table of the file, in file order, named by the table's ``name`` (or its
    key). Fisheye cameras are refused (mvcap models OpenCV's pinhole distortion)."""
    path = Path(path)
    text = read_text(path, "calibration", CalibrationError, "calibration file")
    try:
        data = tomllib.loads(text)
    except (tomllib.TOMLDecodeError, RecursionError) as exc:
        raise CalibrationError(f"{path}: not a readable TOML file ({exc})") from None
    cameras = []
    for key, table in data.items():
        if key == "metadata" or not isinstance(table, dict):
            continue
        missing = [k for k in _KEYS if k not in table]
        if missing:
            raise CalibrationError(f"{path}: [{key}] lacks {', '.join(missing)}")
        if table.get("fisheye", False):
            raise CalibrationError(f"{path}: [{key}] is a fisheye camera, which mvcap cannot model")
        try:
            width, height = (round(float(v)) for v in table["size"])
            K = np.asarray(table["matrix"], dtype=np.float64).reshape(3, 3)
            dist = np.asarray(table["distortions"], dtype=np.float64).ravel()
            rvec = np.asarray(table["rotation"], dtype=np.float64).reshape(3)
            t = np.asarray(table["translation"], dtype=np.float64).reshape(3)
        except (TypeError, ValueError) as exc:
            raise CalibrationError(f"{path}: [{key}]: {exc}") from None
        R = cv2.Rodrigues(rvec)[0]
        cameras.append(
            checked_camera(path, str(table.get("name", key)), K, dist, R, t, width, height)
        )
    if not cameras:
        raise CalibrationError(f"{path}: no camera tables")
    return distinct(path, cameras)
