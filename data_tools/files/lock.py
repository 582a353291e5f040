"""A folder's lock: one writer at a time, released when the process ends, even killed."""

from __future__ import annotations

import fcntl
import os
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from data_tools.errors import CaptureError


@contextmanager
def held(path: Path, busy: str) -> Iterator[None]:
    """Hold the lock of ``path`` for the block: a folder itself (nothing is written into it),
    or a lock file, created if missing; while another process holds it, raise ``busy`` as the
    one-line error."""
    if Path(path).is_dir():
        descriptor = os.open(path, os.O_RDONLY)
    else:
        descriptor = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_APPEND, 0o644)
    try:
        try:
            fcntl.flock(descriptor, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise CaptureError(busy) from None
        yield
    finally:
        os.close(descriptor)
