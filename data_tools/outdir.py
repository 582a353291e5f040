"""Output directories that are written completely or not at all."""

from __future__ import annotations

import os
import shutil
from contextlib import contextmanager
from pathlib import Path

from data_tools.errors import CaptureError


@contextmanager
def fresh_output(out: Path, force: bool):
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
    tmp = out.with_name(f".{out.name}.partial-{os.getpid()}")
    shutil.rmtree(tmp, ignore_errors=True)
    tmp.mkdir()
    try:
        yield tmp
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    old = out.with_name(f".{out.name}.old-{os.getpid()}")
    if out.exists():
        out.rename(old)
    tmp.rename(out)
    shutil.rmtree(old, ignore_errors=True)
