"""Where a capture keeps its raw videos and backgrounds, and the frame ranges they allow."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from data_tools.errors import CaptureError
from data_tools.ingest.video import VideoInfo, find_video, video_info

PLATE_SUFFIXES = (".png", ".jpg", ".jpeg")


@dataclass(frozen=True)
class CameraSource:
    """The raw inputs of one camera: its video, and a background plate image or video."""

    name: str
    video: VideoInfo
    background: Path | None
    offset: int = 0


def camera_sources(root: Path, names: list[str], offsets: dict[str, int]) -> list[CameraSource]:
    """``videos/<cam>.<ext>`` and ``background/<cam>.<png|video>`` for each calibrated camera."""
    unknown = sorted(set(offsets) - set(names))
    if unknown:
        raise CaptureError(f"--offsets names unknown cameras: {', '.join(unknown)}")
    sources = []
    for name in names:
        path = find_video(root / "videos", name)
        if path is None:
            raise CaptureError(f"{root / 'videos'}: no video for calibrated camera {name!r}")
        sources.append(
            CameraSource(name, video_info(path), find_background(root, name), offsets.get(name, 0))
        )
    return sources


def common_frames(sources: list[CameraSource], start: int, stop: int | None, stride: int) -> range:
    """Capture frame numbers ``f`` with video frame ``f + offset`` present in every video."""
    first = max(start, *(-s.offset for s in sources))
    last = min(s.video.n_frames - s.offset for s in sources)
    if stop is not None:
        last = min(last, stop)
    frames = range(first, last, stride)
    if not frames:
        raise CaptureError(
            f"no frame is in every video for --start {start} --stop {stop} with these offsets"
        )
    return frames


def parse_offsets(text: str | None) -> dict[str, int]:
    """``"cam1=3,cam2=-1"`` to ``{"cam1": 3, "cam2": -1}``: video frame = capture frame + offset."""
    if not text:
        return {}
    offsets = {}
    for item in text.split(","):
        name, _, value = item.partition("=")
        try:
            offsets[name.strip()] = int(value)
        except ValueError:
            raise CaptureError(
                f"--offsets {text!r}: expected cam=frames,... with integers"
            ) from None
    return offsets


def find_background(root: Path, name: str) -> Path | None:
    """``background/<name>.png`` (or .jpg), else a background video, else ``None``."""
    folder = root / "background"
    plates = [folder / f"{name}{suffix}" for suffix in PLATE_SUFFIXES]
    existing = [p for p in plates if p.is_file()]
    return existing[0] if existing else find_video(folder, name) if folder.is_dir() else None
