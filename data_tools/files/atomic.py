"""Files and folders that are written completely or not at all.

Every writer of mvcap goes through here: a file is written to a hidden temporary beside it and
renamed over it; a folder is built as a hidden temporary sibling and swapped in once complete. A
process killed at any moment leaves the old version or the new one, and temporaries whose names
match :data:`TEMPORARY`, which :func:`remove_temporaries` deletes on the next run.
"""

from __future__ import annotations

import errno
import os
import shutil
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import IO

from checks.temporary import TEMPORARY, temporary_path
from data_tools.errors import CaptureError
from data_tools.files.links import refuse_loop


@contextmanager
def streamed(path: Path, mode: str = "w", encoding: str | None = "utf-8") -> Iterator[IO]:
    """Yield a file open (``mode`` ``w`` or ``wb``) on a temporary beside ``path``, which
    becomes ``path`` when the block ends; for files written piece by piece."""
    path = Path(path)
    tmp = temporary_path(path)
    try:
        with open(tmp, mode, encoding=None if "b" in mode else encoding) as handle:
            yield handle
        os.replace(tmp, path)
    except OSError as exc:
        tmp.unlink(missing_ok=True)
        if exc.filename is None:  # a failed write (disk full) names no file
            raise OSError(exc.errno, exc.strerror or str(exc), str(path)) from None
        raise
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def write_bytes(path: Path, data: bytes) -> None:
    """Write ``data`` to ``path`` through a temporary file and a rename."""
    with streamed(path, "wb") as handle:
        handle.write(data)


def write_text(path: Path, text: str, encoding: str = "utf-8") -> None:
    """Write ``text`` to ``path`` through a temporary file and a rename."""
    write_bytes(path, text.encode(encoding))


@contextmanager
def replaced_folder(out: Path, force: bool) -> Iterator[Path]:
    """Yield a temporary sibling of ``out`` to write into; it becomes ``out`` on success.

    An existing non-empty ``out`` is refused unless ``force``; with ``force`` it is replaced
    only after the new one is complete, so a failed run never destroys the previous result.
    An ``out`` that is a symbolic link is replaced where it points, the link kept.
    """
    shown, out = Path(out), Path(os.path.realpath(out))
    refuse_loop(shown)
    if out.exists() and not out.is_dir():
        raise CaptureError(f"{shown}: exists and is not a directory")
    if out.is_dir() and any(out.iterdir()) and not force:
        raise CaptureError(f"{shown}: directory is not empty (use --force to replace it)")
    cwd = Path.cwd()
    if out == cwd or out in cwd.parents:
        raise CaptureError(
            f"{shown}: holds the current directory, and the output folder is replaced as a "
            "whole once complete: name a folder to create, e.g. ./capture"
        )
    out.parent.mkdir(parents=True, exist_ok=True)
    remove_temporaries(out.parent, of=out.name)
    tmp = temporary_path(out, "partial-")
    shutil.rmtree(tmp, ignore_errors=True)
    tmp.mkdir()
    try:
        yield tmp
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    old = temporary_path(out, "old-")
    if out.exists():
        out.rename(old)
    tmp.rename(out)
    shutil.rmtree(old, ignore_errors=True)


def remove_temporaries(folder: Path, of: str | None = None) -> None:
    """Delete the temporary files and folders that killed writers left in ``folder`` (those of
    the file or folder named ``of`` only, when given); a temporary of a process that is still
    running is its own and stays."""
    folder = Path(folder)
    if not folder.is_dir():
        return
    for path in folder.iterdir():
        match = TEMPORARY.match(path.name)
        if not match or _running(int(match.group(1))):
            continue
        if of is not None and not path.name.startswith(f".{of}."):
            continue
        if path.is_dir() and not path.is_symlink():
            shutil.rmtree(path)
        else:
            path.unlink(missing_ok=True)


def _running(pid: int) -> bool:
    """Whether process ``pid`` exists (this one included)."""
    try:
        os.kill(pid, 0)
    except OSError as exc:
        return exc.errno == errno.EPERM
    return True
