"""Files and folders that are written completely or not at all.

Every writer of mvcap goes through here: a file is written to a hidden temporary beside it and
renamed over it; a folder is built as a hidden temporary sibling and swapped in once complete. A
process killed at any moment leaves the old version or the new one, and temporaries whose names
match :data:`TEMPORARY`, which :func:`remove_temporaries` deletes on the next run.
"""

from __future__ import annotations

import os
import re
import shutil
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import IO

from data_tools.errors import CaptureError

TEMPORARY = re.compile(r"^\..+\.(tmp\d+|partial-\d+|old-\d+)$")


def temporary_path(path: Path, kind: str = "tmp") -> Path:
    """The hidden sibling ``.<name>.<kind><pid>`` of ``path`` (``kind``: tmp, partial-, old-)."""
    path = Path(path)
    return path.with_name(f".{path.name}.{kind}{os.getpid()}")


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
    """
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise CaptureError(f"{out}: exists and is not a directory")
    if out.is_dir() and any(out.iterdir()) and not force:
        raise CaptureError(f"{out}: directory is not empty (use --force to replace it)")
    out.parent.mkdir(parents=True, exist_ok=True)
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


def remove_temporaries(folder: Path) -> None:
    """Delete the temporary files and folders that killed writers left in ``folder``."""
    folder = Path(folder)
    if not folder.is_dir():
        return
    for path in folder.iterdir():
        if not TEMPORARY.match(path.name):
            continue
        if path.is_dir() and not path.is_symlink():
            shutil.rmtree(path)
        else:
            path.unlink()
