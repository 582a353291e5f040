"""CSV tables written atomically."""

from __future__ import annotations

import csv
import io
from pathlib import Path

from data_tools.files.atomic import write_text


def write_csv(path: Path, rows: list[dict]) -> None:
    """Rows (dicts; the header is the union of their keys, in first-seen order) as CSV."""
    header = list(dict.fromkeys(key for row in rows for key in row))
    buffer = io.StringIO()
    writer = csv.DictWriter(buffer, fieldnames=header, lineterminator="\n")
    writer.writeheader()
    writer.writerows(rows)
    write_text(path, buffer.getvalue())
