"""The names of the temporaries a writer leaves beside its target while it writes: hidden
siblings ``.<name>.<kind><pid>``, which a run's clean-up finds by :data:`TEMPORARY` whichever
package wrote them (data_tools' atomic writers, recon's PLY writer)."""

from __future__ import annotations

import os
import re
from pathlib import Path

TEMPORARY = re.compile(r"^\..+\.(?:tmp|partial-|old-)(\d+)$")


def temporary_path(path: Path, kind: str = "tmp") -> Path:
    """The hidden sibling ``.<name>.<kind><pid>`` of ``path`` (``kind``: tmp, partial-, old-)."""
    path = Path(path)
    return path.with_name(f".{path.name}.{kind}{os.getpid()}")
