"""The frames of an AVI file whose data is not where its index puts it.

FFmpeg, and so OpenCV, read an AVI's chunks one after the other; over a damaged stretch they
resynchronise on the next chunk they recognise and number it as if nothing were lost, so every
later frame comes out one or more places early. The ``idx1`` index at the end of the file still
lists where each frame's chunk starts: a frame whose chunk header is not found there is
damaged. (OpenDML files may index their later parts elsewhere; only ``idx1`` is checked.)
"""

from __future__ import annotations

import struct
from pathlib import Path

_HEADER = struct.Struct("<4sI")
_ENTRY = struct.Struct("<4sIII")


def damaged_frames(path: Path) -> list[int] | None:
    """Indices (in decoding order) of the video frames whose chunk is not at the offset the
    ``idx1`` index gives; ``None`` when the file has no readable index to check against."""
    with open(path, "rb") as fh:
        data = fh.read(12)
        if len(data) < 12 or data[:4] != b"RIFF" or data[8:12] != b"AVI ":
            return None
        movi, index = _top_chunks(fh)
        if movi is None or index is None:
            return None
        entries = _video_entries(fh, *index)
        if not entries:
            return None
        base = _base(fh, movi, entries[0])
        if base is None:
            return None
        return [k for k, entry in enumerate(entries) if not _chunk_at(fh, base, entry)]


def _top_chunks(fh) -> tuple[int | None, tuple[int, int] | None]:
    """The file offset of the ``movi`` list's type tag and ``(offset, size)`` of ``idx1``."""
    movi = index = None
    position = 12
    while True:
        fh.seek(position)
        header = fh.read(8)
        if len(header) < 8:
            return movi, index
        tag, size = _HEADER.unpack(header)
        if tag == b"LIST" and fh.read(4) == b"movi":
            movi = position + 8
        elif tag == b"idx1":
            index = (position + 8, size)
        position += 8 + size + (size & 1)


def _video_entries(fh, offset: int, size: int) -> list[tuple[bytes, int, int]]:
    """``(chunk id, offset, size)`` of the first video stream's frames (``##dc``/``##db``)."""
    fh.seek(offset)
    data = fh.read(size)
    entries, stream = [], None
    for start in range(0, len(data) - _ENTRY.size + 1, _ENTRY.size):
        tag, _, chunk_offset, chunk_size = _ENTRY.unpack_from(data, start)
        if tag[2:] not in (b"dc", b"db") or (stream is not None and tag[:2] != stream):
            continue
        stream = tag[:2]
        entries.append((tag, chunk_offset, chunk_size))
    return entries


def _base(fh, movi: int, first: tuple[bytes, int, int]) -> int | None:
    """What index offsets count from: the ``movi`` tag (the usual) or the file's start."""
    for base in (movi, 0):
        if _chunk_at(fh, base, first):
            return base
    return None


def _chunk_at(fh, base: int, entry: tuple[bytes, int, int]) -> bool:
    tag, offset, size = entry
    fh.seek(base + offset)
    return fh.read(_HEADER.size) == _HEADER.pack(tag, size)
