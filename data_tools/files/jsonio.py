"""JSON files read with one-line errors and written atomically."""

from __future__ import annotations

import json
from pathlib import Path

from checks.files import read_text
from data_tools.errors import CaptureError
from data_tools.files.atomic import streamed, write_text


def read_json(path: Path, kind: str = "record"):
    """The value in JSON file ``path``, a regular file of at most :data:`checks.files.LIMITS`
    of ``kind``; anything else, malformed or too deeply nested JSON included, is a one-line
    :class:`CaptureError`, which callers reading OUT's own records take as a broken record."""
    path = Path(path)
    text = read_text(path, kind, CaptureError)
    try:
        return json.loads(text)
    except json.JSONDecodeError as exc:
        raise CaptureError(f"{path}: invalid JSON at line {exc.lineno}: {exc.msg}") from None
    except RecursionError:
        raise CaptureError(f"{path}: invalid JSON: nested too deeply to read") from None


def write_json(path: Path, data, indent: int | None = 1, rows: str | None = None) -> None:
    """Write ``data`` as JSON through a temporary file and a rename.

    ``rows``: a key of the object ``data`` whose list is written last, one item per line as it
    goes, so that a long list (the frames of a long sequence) stays readable and small and is
    never held as one string.
    """
    if rows is None:
        write_text(path, json.dumps(data, indent=indent, allow_nan=False) + "\n")
        return
    items = data[rows]
    with streamed(path) as handle:
        handle.write("{\n")
        for key, value in data.items():
            if key != rows:
                handle.write(f" {json.dumps(key)}: {json.dumps(value, allow_nan=False)},\n")
        handle.write(f" {json.dumps(rows)}: [")
        for i, item in enumerate(items):
            handle.write(("\n  " if i == 0 else ",\n  ") + json.dumps(item, allow_nan=False))
        handle.write("\n ]\n}\n" if items else "]\n}\n")
