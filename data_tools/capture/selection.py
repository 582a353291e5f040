"""Parsing of user selections: frame slices, cameras held out and image resolutions."""

from __future__ import annotations

from dataclasses import dataclass

from data_tools.errors import CaptureError

# What --frames takes, for help texts and errors.
FRAMES_HELP = (
    "frames by number, as their files are named: A:B those numbered A to B-1, A:B:S every "
    "S-th of them, N frame N (e.g. 200:260, 200:260:2, ::2)"
)


@dataclass(frozen=True)
class CameraSelection:
    """The ``[cameras]`` table: cameras held out of every step (the reconstruction, the
    keypoints the tracker fits; `mvcap skeleton --exclude` for the skeleton), so that the
    result can be judged in them (`mvcap eval --keypoints`).

    Attributes:
        exclude: camera names (default none).
    """

    exclude: tuple[str, ...] = ()

    def __post_init__(self):
        names = tuple(self.exclude)
        if any(not isinstance(n, str) or not n or "," in n for n in names):
            raise CaptureError(f"exclude {list(names)!r}: expected camera names")
        repeated = sorted({n for n in names if names.count(n) > 1})
        if repeated:
            raise CaptureError(f"exclude: {', '.join(repeated)} named twice")
        object.__setattr__(self, "exclude", names)


def parse_cameras(text: str | None) -> tuple[str, ...] | None:
    """``"cam1,cam2"`` to ``("cam1", "cam2")``; ``None`` for ``None`` (not given)."""
    if text is None:
        return None
    return tuple(name.strip() for name in text.split(",") if name.strip())


def parse_slice(text: str, label: str = "--frames") -> slice:
    """``"A:B"``, ``"A:B:S"``, ``":B"``, ... or one number ``"N"`` as a slice of frame numbers
    (``N``: ``N:N+1``), with numbers >= 0 and a positive step (frames stay in time order);
    errors name the value as ``label`` (the flag or the configuration key it came from)."""
    parts = text.split(":")
    if len(parts) > 3:
        raise CaptureError(f"{label} {text!r}: expected A:B or A:B:S")
    try:
        values = [int(p) if p.strip() else None for p in parts]
    except ValueError:
        raise CaptureError(f"{label} {text!r}: expected integers in A:B:S") from None
    if len(values) == 1 and values[0] is None:
        raise CaptureError(f"{label}: empty selection")
    if len(values) == 3 and values[2] is not None and values[2] < 1:
        raise CaptureError(
            f"{label} {text!r}: step must not be zero"
            if values[2] == 0
            else f"{label} {text!r}: step must be positive (frames are kept in time order)"
        )
    if any(v is not None and v < 0 for v in values[:2]):
        raise CaptureError(f"{label} {text!r}: frame numbers are 0 or more ({FRAMES_HELP})")
    return slice(values[0], values[0] + 1) if len(values) == 1 else slice(*values)


def select(frames: list[str], selection: str | None, label: str = "--frames") -> list[str]:
    """The frame ids (``000200``) ``selection`` picks by their numbers (see
    :func:`parse_slice`: ``200:260:2`` takes every other frame numbered 200 to 259 that there
    is); all of them for ``None``."""
    frames = list(frames)
    if selection is None:
        return frames
    numbers = parse_slice(selection, label)
    low = -1 if numbers.start is None else numbers.start
    high = float("inf") if numbers.stop is None else numbers.stop
    picked = [f for f in frames if low <= int(f) < high][:: numbers.step or 1]
    if not picked:
        there = f"{frames[0]} .. {frames[-1]} ({len(frames)})" if frames else "none"
        raise CaptureError(
            f"{label} {selection!r} selects no frame: it takes frame numbers, and the frames "
            f"are {there}"
        )
    return picked


def parse_resolution(text: str) -> tuple[int, int]:
    """``"WxH"`` to ``(width, height)`` in pixels."""
    try:
        width, height = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise CaptureError(f"--resolution {text!r}: expected WIDTHxHEIGHT, e.g. 1024x768") from None
    if not (16 <= width <= 16384 and 16 <= height <= 16384):
        raise CaptureError(f"--resolution {text!r}: width and height must be 16..16384 pixels")
    return width, height
