"""SHA-256 digests of files, of JSON-able values and of cameras: what provenance records
compare."""

from __future__ import annotations

import hashlib
import json
from collections.abc import Sequence
from pathlib import Path

from checks.files import opened
from data_tools.errors import CaptureError
from recon.camera import Camera


def file_digest(path: Path) -> str:
    """Hex SHA-256 of the bytes of the regular file ``path``."""
    digest = hashlib.sha256()
    with opened(path, None, CaptureError) as fh:
        for chunk in iter(lambda: fh.read(1 << 20), b""):
            digest.update(chunk)
    return digest.hexdigest()


def value_digest(value) -> str:
    """Hex SHA-256 of ``value`` as canonical JSON (sorted keys)."""
    text = json.dumps(value, sort_keys=True, separators=(",", ":"), allow_nan=False)
    return hashlib.sha256(text.encode()).hexdigest()


def folder_digests(folder: Path, names: tuple[str, ...]) -> dict[str, str] | None:
    """``{name: digest}`` of the files ``names`` (relative paths) under ``folder``; ``None``
    when one of them is missing or unreadable."""
    try:
        return {name: file_digest(Path(folder) / name) for name in names}
    except (OSError, CaptureError):
        return None


def calibration_digest(cameras: Sequence[Camera]) -> str:
    """Hex SHA-256 of the cameras' parameters (exact floats), in the order given."""
    return value_digest(
        [
            [
                cam.name,
                cam.width,
                cam.height,
                *(a.tolist() for a in (cam.K, cam.dist, cam.R, cam.t)),
            ]
            for cam in cameras
        ]
    )
