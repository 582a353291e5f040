"""Where a capture keeps its raw videos and backgrounds, and the frame ranges they allow."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from data_tools.errors import CaptureError
from data_tools.ingest.avi_index import damaged_frames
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
        info, offset = video_info(path), offsets.get(name, 0)
        if abs(offset) >= max(info.n_frames, 1):
            raise CaptureError(
                f"--offsets {name}={offset}: beyond the {info.n_frames} frames of {path}"
            )
        sources.append(CameraSource(name, info, find_background(root, name), offset))
    return sources


def check_in_step(sources: list[CameraSource], stop: int | None) -> None:
    """Refuse, before anything is written, a take video that lost frames before capture frame
    ``stop`` (``None``: the end of the longest video): past the loss its frame k would be the
    true frame k + lost, out of step with the other cameras.

    A loss shows as a gap in the frame timestamps, as chunks missing where an AVI's index puts
    them (which timestamps do not show: AVI numbers what it reads), or as fewer decoded frames
    than the container lists, beyond the shortfall every camera has (a packed MPEG-4 AVI
    decodes one or two frames fewer than it lists).
    """
    end = stop if stop is not None else max(s.video.n_frames - s.offset for s in sources)
    for source, first, what in _losses(sources):
        if first is None or first - source.offset < end:
            raise CaptureError(f"{source.video.path}: camera {source.name!r}: {what}")


def _losses(sources: list[CameraSource]):
    """``(source, first video frame not to trust or None where unknown, the refusal's words)``
    per loss; a camera's shortfall is only reported where no loss was located."""
    located = set()
    for source in sources:
        video = source.video
        if video.gap is not None:
            first, lost = video.gap
            located.add(source.name)
            what = f"{lost} frame(s) are missing before video frame {first}"
            yield source, first - 1, _shifted(what, source, first - 1)
        avi = video.path.suffix.lower() == ".avi"
        damaged = damaged_frames(video.path) if avi else None
        if damaged:
            span = f"{damaged[0]}-{damaged[-1]}" if len(damaged) > 1 else str(damaged[0])
            what = f"video frame(s) {span} are damaged (not where the AVI index puts them)"
            located.add(source.name)
            yield source, damaged[0] - 1, _shifted(what, source, damaged[0] - 1)
    listed = [s for s in sources if s.video.declared > 0]
    short = {s.name: s.video.declared - s.video.n_frames for s in listed}
    usual = _usual(list(short.values()))
    counts = ", ".join(f"{s.name} {s.video.n_frames} of {s.video.declared}" for s in listed)
    for source in (s for s in listed if s.name not in located and short[s.name] != usual):
        video, lacking = source.video, short[source.name]
        if lacking < usual:
            yield (
                source,
                None,
                (
                    f"its video decodes {video.n_frames} of the {video.declared} frames its "
                    f"container lists, where the other cameras' lack {usual} ({counts}), so one "
                    "of them may be out of step: re-export the videos alike (with one encoder)"
                ),
            )
            continue
        where = None if video.path.suffix.lower() == ".avi" else video.n_frames
        beyond = f" beyond the {usual} the other cameras' videos lack too" if usual else ""
        what = (
            f"{lacking - usual} of the {video.declared} frames its container lists do not "
            f"decode{beyond} ({counts})"
        )
        yield source, where, _shifted(what, source, where)


def _usual(shortfalls: list[int]) -> int:
    """The shortfall most cameras have (the smallest of the most common), 0 for none."""
    if not shortfalls:
        return 0
    return min(set(shortfalls), key=lambda n: (-shortfalls.count(n), n))


def _shifted(what: str, source: CameraSource, first: int | None) -> str:
    """``what``, what it means, and the ``--stop`` that keeps the frames before video frame
    ``first`` (``None``: where the damage is, is not known)."""
    if first is None:
        advice = "repair or re-export the video (where the damage is, the file does not tell)"
    else:
        stop = max(first - source.offset, 0)
        advice = (
            f"repair or re-export the video, or ingest only the frames before with --stop {stop}"
        )
    return (
        f"{what}, so its frames from there on cannot be matched with the other cameras': {advice}"
    )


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
            offset = int(value)
        except ValueError:
            raise CaptureError(
                f"--offsets {text!r}: expected cam=frames,... with integers"
            ) from None
        if name.strip() in offsets:
            raise CaptureError(f"--offsets {text!r}: camera {name.strip()!r} is named twice")
        offsets[name.strip()] = offset
    return offsets


def find_background(root: Path, name: str) -> Path | None:
    """``background/<name>.png`` (or .jpg), else a background video, else ``None``."""
    folder = root / "background"
    plates = [folder / f"{name}{suffix}" for suffix in PLATE_SUFFIXES]
    existing = [p for p in plates if p.is_file()]
    return existing[0] if existing else find_video(folder, name) if folder.is_dir() else None
