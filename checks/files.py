"""Files a user names: regular files only, each kind with a size cap, and names that stay
inside the folder they are relative to.

Every reader of a user's file goes through :func:`read_bytes` (or :func:`read_text`,
:func:`opened`), or, where a library opens the file itself (pycolmap, Pillow, OpenCV), checks
it first with :func:`regular_file`: a device (``/dev/zero``), a FIFO or a folder is refused at
once, before anything blocks or reads without end, and a file larger than its kind ever is
(:data:`LIMITS`) before it is read into memory.
"""

from __future__ import annotations

import os
import stat
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import BinaryIO

MIB = 1 << 20
# The most bytes a file of each kind may hold, far above what they hold: calibrations,
# configurations and skeletons of a few kB; a track.json of about 2 kB per frame; the CMU
# clips' BVH up to 3.4 MB; a body's mesh at 1 cm about 10 MB.
LIMITS = {
    "calibration": 64 * MIB,  # OpenCV xml/yml, Pose2Sim TOML, Middlebury par
    "configuration": 64 * MIB,  # --config TOML, OUT/config.toml
    "skeleton": 64 * MIB,  # skeleton.json, --template
    "record": 1024 * MIB,  # JSON: track.json, eval.json, run.json, frame records, capture.json
    "motion": 1024 * MIB,  # BVH
    "image": 1024 * MIB,
    "mesh": 4096 * MIB,  # PLY
    "model": 4096 * MIB,  # a COLMAP model's files (points3D grows with the scene)
    "arrays": 4096 * MIB,  # OUT's .npz: visibility per vertex and camera, eval's distances
}
_NOT_REGULAR = {
    stat.S_IFDIR: "a folder",
    stat.S_IFCHR: "a character device",
    stat.S_IFBLK: "a block device",
    stat.S_IFIFO: "a FIFO",
    stat.S_IFSOCK: "a socket",
}


@contextmanager
def opened(
    path: Path, kind: str | None, error: type[Exception], what: str = "file"
) -> Iterator[BinaryIO]:
    """``path`` open for reading, once it is known to be a regular file of at most
    ``LIMITS[kind]`` bytes (``kind`` ``None``: any size); else ``error`` in one line, ``what``
    naming the file in it (``calibration file not found``)."""
    try:
        # without blocking: opening a FIFO would wait for a writer
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | os.O_CLOEXEC)
    except FileNotFoundError:
        raise error(f"{path}: {what} not found") from None
    except (OSError, ValueError) as exc:  # a link loop, no permission, a NUL byte
        reason = exc.strerror if isinstance(exc, OSError) and exc.strerror else exc
        raise error(f"{path}: cannot read ({reason})") from None
    try:
        _check(path, os.fstat(fd), kind, error, what)
    except BaseException:
        os.close(fd)
        raise
    with os.fdopen(fd, "rb") as handle:
        yield handle


def regular_file(path: Path, kind: str | None, error: type[Exception], what: str = "file") -> None:
    """Refuse ``path`` as :func:`opened` does, for a library that opens it itself."""
    with opened(path, kind, error, what):
        pass


def read_bytes(path: Path, kind: str, error: type[Exception], what: str = "file") -> bytes:
    """The bytes of ``path``, checked as :func:`opened` says."""
    with opened(path, kind, error, what) as handle:
        size = os.fstat(handle.fileno()).st_size
        try:
            data = handle.read(size + 1)
        except OSError as exc:
            raise error(f"{path}: cannot read ({exc.strerror or exc})") from None
    if len(data) > size:
        raise error(f"{path}: grew while it was read")
    return data


def read_text(
    path: Path, kind: str, error: type[Exception], what: str = "file", encoding: str = "utf-8"
) -> str:
    """:func:`read_bytes` decoded; a file that is not ``encoding`` is ``error`` too."""
    try:
        return read_bytes(path, kind, error, what).decode(encoding)
    except UnicodeDecodeError as exc:
        raise error(f"{path}: cannot read ({exc})") from None


def inside(
    folder: Path, name: str | Path, error: type[Exception], what: str, absolute: bool = True
) -> Path:
    """``folder / name``, which must lead inside ``folder`` once symbolic links are followed;
    an absolute ``name`` is the user's own choice, kept as it is where ``absolute`` (else it is
    refused as well: a name a file holds). ``what``: how ``name`` is shown in the error."""
    path = Path(folder) / name
    if absolute and Path(name).is_absolute():
        return path
    try:
        stays = path.resolve().is_relative_to(Path(folder).resolve())
    except (OSError, RuntimeError, ValueError):  # a link loop, a NUL byte
        stays = False
    if not stays:
        raise error(
            f"{what} leads outside {folder} (a path named relative to it must stay inside it)"
        )
    return path


def _check(path: Path, info: os.stat_result, kind: str | None, error, what: str) -> None:
    if not stat.S_ISREG(info.st_mode):
        found = _NOT_REGULAR.get(stat.S_IFMT(info.st_mode), "a special file")
        raise error(f"{path}: is {found}, not a regular {what}")
    limit = None if kind is None else LIMITS[kind]
    if limit is not None and info.st_size > limit:
        raise error(f"{path}: {_mib(info.st_size)}, over the {_mib(limit)} limit of {kind} files")


def _mib(size: int) -> str:
    return f"{size / MIB:.0f} MiB"
