"""``CAPTURE/capture.json``: what a capture declares about itself, today its frame rate.

``{"fps": 50.0}``: frame numbers per second, so frame ``n`` is at ``n / fps`` seconds. `mvcap
ingest` writes it from the videos (the container's rate: with ``--stride 2`` the frames are
numbered 0, 2, 4, ... and lie 2 / fps apart); image folders may declare one by hand. Without the
file the rate is :data:`DEFAULT_FPS`.

Every frame rate that enters mvcap (``--fps``, ``[track] fps``, capture.json, a video's
container, a BVH clip's ``Frame Time``) lies in :data:`FRAME_RATES`: a frame every 10 s to
10 000 per second. Outside it the motion files' times overflow or vanish (``1e300`` fps: a
C3D writer's assertion; ``1e-300``: infinite times).
"""

from __future__ import annotations

from pathlib import Path

from checks.numbers import between, within
from data_tools.errors import CaptureError
from data_tools.files.jsonio import read_json, write_json

CAPTURE_INFO = "capture.json"
DEFAULT_FPS = 25.0
FRAME_RATES = between(0.1, 10_000)


def check_fps(name: str, fps) -> float:
    """``fps`` as a float when it lies in :data:`FRAME_RATES`, else a one-line error that
    starts with ``name`` (``fps``, ``--fps``, a file)."""
    within(name, fps, FRAME_RATES, CaptureError, "frames per second")
    return float(fps)


def read_fps(root: Path) -> float | None:
    """The frame rate ``root/capture.json`` declares, ``None`` without the file."""
    path = Path(root) / CAPTURE_INFO
    if not path.exists():
        return None
    data = read_json(path)
    if not isinstance(data, dict) or "fps" not in data:
        raise CaptureError(f'{path}: expected {{"fps": frames per second}}, got {data!r:.100}')
    return check_fps(f"{path}: fps", data["fps"])


def write_fps(root: Path, fps: float) -> None:
    """Declare ``fps`` in ``root/capture.json``, keeping what else it holds."""
    check_fps("frame rate", fps)
    path = Path(root) / CAPTURE_INFO
    data = read_json(path) if path.exists() else {}
    write_json(path, (data if isinstance(data, dict) else {}) | {"fps": float(fps)})
