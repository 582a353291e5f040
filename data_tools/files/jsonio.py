"""JSON files read with one-line errors and written atomically."""

from __future__ import annotations

import json
from pathlib import Path

from data_tools.errors import CaptureError
from data_tools.files.atomic import write_text


def read_json(path: Path):
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise CaptureError(f"{path}: file not found") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise CaptureError(f"{path}: cannot read ({exc})") from None
    try:
        return json.loads(text)
    except json.JSONDecodeError as exc:
        raise CaptureError(f"{path}: invalid JSON at line {exc.lineno}: {exc.msg}") from None


def write_json(path: Path, data, indent: int | None = 1) -> None:
    """Write ``data`` as JSON through a temporary file and a rename."""
    write_text(path, json.dumps(data, indent=indent, allow_nan=False) + "\n")
