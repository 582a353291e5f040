"""``CAPTURE/capture.json``: what a capture declares about itself, today its frame rate.

``{"fps": 50.0}``: frame numbers per second, so frame ``n`` is at ``n / fps`` seconds. `mvcap
ingest` writes it from the videos (the container's rate: with ``--stride 2`` the frames are
numbered 0, 2, 4, ... and lie 2 / fps apart); image folders may declare one by hand. Without the
file the rate is :data:`DEFAULT_FPS`.
"""

from __future__ import annotations

import math
from pathlib import Path

from data_tools.errors import CaptureError
from data_tools.files.jsonio import read_json, write_json

CAPTURE_INFO = "capture.json"
DEFAULT_FPS = 25.0


def read_fps(root: Path) -> float | None:
    """The frame rate ``root/capture.json`` declares, ``None`` without the file."""
    path = Path(root) / CAPTURE_INFO
    if not path.exists():
        return None
    data = read_json(path)
    fps = data.get("fps") if isinstance(data, dict) else None
    if isinstance(fps, bool) or not isinstance(fps, (int, float)) or not 0 < fps < math.inf:
        raise CaptureError(f'{path}: expected {{"fps": frames per second > 0}}, got {data!r}')
    return float(fps)


def write_fps(root: Path, fps: float) -> None:
    """Declare ``fps`` in ``root/capture.json``, keeping what else it holds."""
    if not 0 < fps < math.inf:
        raise CaptureError(f"frame rate {fps}: must be a positive number of frames per second")
    path = Path(root) / CAPTURE_INFO
    data = read_json(path) if path.exists() else {}
    write_json(path, (data if isinstance(data, dict) else {}) | {"fps": float(fps)})
