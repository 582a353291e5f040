"""EasyMocap calibration: ``intri.yml`` (K_, dist_, optional W_/H_), ``extri.yml`` (R_/Rot_, T_)."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

import cv2
import numpy as np

from recon.calibration.common import checked_camera
from recon.calibration.filestorage import (
    open_storage,
    read_int,
    read_matrix,
    read_names,
    write_storage,
)
from recon.camera import Camera
from recon.errors import CalibrationError


def read_easymocap(
    intri_path: Path, extri_path: Path, sizes: Mapping[str, tuple[int, int]] | None = None
) -> list[Camera]:
    """Read cameras from EasyMocap ``intri.yml`` and ``extri.yml`` (metres).

    Args:
        sizes: ``{name: (width, height)}`` used where ``intri.yml`` has no ``W_``/``H_`` entry.
    """
    intri_path, extri_path = Path(intri_path), Path(extri_path)
    sizes = sizes or {}
    with open_storage(intri_path) as fs:
        names = read_names(fs, intri_path)
        intrinsics = {}
        for name in names:
            K = read_matrix(fs, intri_path, f"K_{name}", (9,)).reshape(3, 3)
            dist = read_matrix(fs, intri_path, f"dist_{name}", (4, 5, 8), required=False)
            wh = (read_int(fs, intri_path, f"W_{name}"), read_int(fs, intri_path, f"H_{name}"))
            if None in wh:
                if name not in sizes:
                    raise CalibrationError(
                        f"{intri_path}: no W_{name}/H_{name} and no image to take the size from"
                    )
                wh = sizes[name]
            # checked here, with neutral extrinsics, so that a bad K, distortion or size is
            # reported against intri.yml, the file that holds them
            checked_camera(intri_path, name, K, dist, np.eye(3), np.zeros(3), *wh)
            intrinsics[name] = (K, dist, wh)
    with open_storage(extri_path) as fs:
        extri_names = read_names(fs, extri_path)
        if set(extri_names) != set(names):
            raise CalibrationError(
                f"{extri_path}: cameras {sorted(extri_names)} differ from intri.yml's "
                f"{sorted(names)}"
            )
        cameras = []
        for name in names:
            K, dist, (width, height) = intrinsics[name]
            R = read_matrix(fs, extri_path, f"Rot_{name}", (9,), required=False)
            if R is None:
                rvec = read_matrix(fs, extri_path, f"R_{name}", (3,))
                R = cv2.Rodrigues(rvec)[0]
            T = read_matrix(fs, extri_path, f"T_{name}", (3,))
            cameras.append(
                checked_camera(extri_path, name, K, dist, np.reshape(R, (3, 3)), T, width, height)
            )
    return cameras


def write_easymocap(cameras: Sequence[Camera], intri_path: Path, extri_path: Path) -> None:
    """Write cameras as EasyMocap ``intri.yml`` / ``extri.yml`` (with ``W_``/``H_``)."""
    names = [cam.name for cam in cameras]
    with write_storage(intri_path) as fs:
        fs.write("names", names)
        for cam in cameras:
            fs.write(f"K_{cam.name}", cam.K)
            fs.write(
                f"dist_{cam.name}", cam.dist[None, :5] if not cam.dist[5:].any() else cam.dist[None]
            )
            fs.write(f"W_{cam.name}", cam.width)
            fs.write(f"H_{cam.name}", cam.height)
    with write_storage(extri_path) as fs:
        fs.write("names", names)
        for cam in cameras:
            fs.write(f"R_{cam.name}", cv2.Rodrigues(cam.R)[0])
            fs.write(f"Rot_{cam.name}", cam.R)
            fs.write(f"T_{cam.name}", cam.t[:, None])
