"""SHA-256 digests of files and of JSON-able values: what provenance records compare."""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

from checks.files import opened
from data_tools.errors import CaptureError


def file_digest(path: Path) -> str:
    """Hex SHA-256 of the bytes of the regular file ``path``."""
    digest = hashlib.sha256()
    with opened(path, None, CaptureError) as fh:
        for chunk in iter(lambda: fh.read(1 << 20), b""):
            digest.update(chunk)
    return digest.hexdigest()


def value_digest(value) -> str:
    """Hex SHA-256 of ``value`` as canonical JSON (sorted keys)."""
    text = json.dumps(value, sort_keys=True, separators=(",", ":"), allow_nan=False)
    return hashlib.sha256(text.encode()).hexdigest()


def folder_digests(folder: Path, names: tuple[str, ...]) -> dict[str, str] | None:
    """``{name: digest}`` of the files ``names`` (relative paths) under ``folder``; ``None``
    when one of them is missing or unreadable."""
    try:
        return {name: file_digest(Path(folder) / name) for name in names}
    except (OSError, CaptureError):
        return None
