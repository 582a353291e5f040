"""Paths that lead nowhere: symbolic links in a loop."""

from __future__ import annotations

import errno
import os
from pathlib import Path

from data_tools.errors import CaptureError


def refuse_loop(path: Path) -> None:
    """Refuse ``path`` when following it, or a folder above it, runs round symbolic links that
    lead back to themselves (``ln -s b a; ln -s a b``): nothing can be read or made there."""
    try:
        os.stat(path)
    except OSError as exc:
        if exc.errno == errno.ELOOP:
            raise CaptureError(
                f"{path}: symbolic links in a loop (it, or a folder above it, leads back to "
                "itself): remove or re-point the link, or give another path"
            ) from None


def refuse_loops_in(folder: Path) -> None:
    """Refuse a looping link among the entries of ``folder`` (where there is one): it would
    pass for a missing file or folder, or fail as one that exists."""
    if Path(folder).is_dir():
        for entry in Path(folder).iterdir():
            refuse_loop(entry)
