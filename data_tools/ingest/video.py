"""Video files: size, length, and decoding selected frames in order."""

from __future__ import annotations

import functools
from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from checks.files import regular_file
from data_tools.errors import CaptureError

VIDEO_SUFFIXES = (".avi", ".mp4", ".mov", ".mkv", ".m4v", ".webm", ".mpg", ".mpeg")


@dataclass(frozen=True)
class VideoInfo:
    """What one pass through a video tells.

    Attributes:
        n_frames: the frames that decode; ``declared``: those the container lists (0: it does
            not say).
        gap: ``(k, lost)`` when frame k's timestamp shows ``lost`` frames missing just before
            it (a damaged stretch the decoder skipped), else ``None``.
    """

    path: Path
    n_frames: int
    fps: float
    width: int
    height: int
    declared: int = 0
    gap: tuple[int, int] | None = None


def find_video(folder: Path, stem: str) -> Path | None:
    """``folder/<stem>.<video extension>``, or ``None`` when there is none."""
    matches = sorted(
        p for p in Path(folder).glob(f"{stem}.*") if p.suffix.lower() in VIDEO_SUFFIXES
    )
    if len(matches) > 1:
        raise CaptureError(
            f"{folder}: several videos for {stem!r}: {', '.join(p.name for p in matches)}"
        )
    return matches[0] if matches else None


def video_info(path: Path) -> VideoInfo:
    """Size, rate, the number of frames that really decode and their timestamps' gaps.

    The container's frame count is often wrong by a few frames (it is for the uu recording),
    so the frames are counted by grabbing through the file once (remembered per file version).
    """
    path = Path(path)
    regular_file(path, None, CaptureError, "video")
    stat = path.stat()
    return _video_info(path.resolve(), stat.st_mtime_ns, stat.st_size)


@functools.lru_cache(maxsize=256)
def _video_info(path: Path, mtime_ns: int, size: int) -> VideoInfo:
    capture = _open(path)
    try:
        fps = float(capture.get(cv2.CAP_PROP_FPS))
        width = int(capture.get(cv2.CAP_PROP_FRAME_WIDTH))
        height = int(capture.get(cv2.CAP_PROP_FRAME_HEIGHT))
        declared = max(0, int(capture.get(cv2.CAP_PROP_FRAME_COUNT)))
        stamps = []
        while capture.grab():
            stamps.append(capture.get(cv2.CAP_PROP_PTS))
    finally:
        capture.release()
    if not stamps or width <= 0:
        raise CaptureError(f"{path}: no frames could be decoded")
    return VideoInfo(Path(path), len(stamps), fps, width, height, declared, _gap(stamps))


def _gap(stamps: list[float]) -> tuple[int, int] | None:
    """The first frame after which the timestamps stay ahead of the frame count: ``(k, lost)``
    with ``lost`` frames missing before frame k, or ``None``.

    Frames are counted in the median step between timestamps; a stamp repeated and one skipped
    (the uu recording's packed MPEG-4 has such pairs) even out, a lost frame does not.
    """
    steps = np.diff(np.asarray(stamps, dtype=np.float64))
    if len(steps) == 0 or not np.all(np.isfinite(steps)):
        return None
    step = np.median(steps[steps > 0]) if (steps > 0).any() else 0.0
    if step <= 0:
        return None
    ahead = np.rint((np.asarray(stamps) - stamps[0]) / step) - np.arange(len(stamps))
    if ahead[-1] < 1:
        return None
    settled = np.nonzero(ahead < ahead[-1])[0]  # the last frame not yet as far ahead
    first = int(settled[-1]) + 1 if len(settled) else 0
    return first, int(ahead[-1])


def read_frames(path: Path, indices: Iterable[int]) -> Iterator[tuple[int, np.ndarray]]:
    """Decode frames ``indices`` (ascending) as ``(index, (H, W, 3) uint8 RGB)``.

    Decodes sequentially (grab, then retrieve only what is asked for): seeking is not frame
    exact for every codec. A frame that cannot be decoded ends the iteration with an error.
    """
    wanted = sorted(set(int(i) for i in indices))
    capture = _open(path)
    try:
        position = 0
        for index in wanted:
            while position < index:
                if not capture.grab():
                    raise CaptureError(
                        f"{path}: the video ends at frame {position}, before {index}"
                    )
                position += 1
            ok, frame = capture.read()
            position += 1
            if not ok:
                raise CaptureError(f"{path}: cannot decode frame {index} (truncated video?)")
            yield index, cv2.cvtColor(frame, cv2.COLOR_BGR2RGB)
    finally:
        capture.release()


def _open(path: Path) -> cv2.VideoCapture:
    regular_file(path, None, CaptureError, "video")
    capture = cv2.VideoCapture(str(path))
    if not capture.isOpened():
        raise CaptureError(f"{path}: not a video OpenCV can decode")
    return capture
