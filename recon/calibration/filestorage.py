"""Checked access to OpenCV FileStorage files (yml/xml), shared by the readers.

Reading parses the files in Python (PyYAML's safe loader, the standard library's expat-based
XML parser): OpenCV's own parser corrupts memory or never returns on some malformed files
(found by ``tests/test_reader_properties.py``), and calibration files come from users. The
subset read is what calibration files use: a top-level map of scalars, sequences and
``opencv-matrix`` entries. Writing goes through ``cv2.FileStorage``.
"""

from __future__ import annotations

import math
import re
import xml.etree.ElementTree as ElementTree
from contextlib import contextmanager
from pathlib import Path

import cv2
import numpy as np
import yaml

from checks.files import read_text
from recon.errors import CalibrationError

_DIRECTIVE = re.compile(r"^%YAML[: ]?[0-9.]*[ \t]*$", re.MULTILINE)
_DEPTH = re.compile(r"^([0-9]*)([ucwsifdh])$")
_SPECIAL = {".nan": math.nan, ".inf": math.inf, "-.inf": -math.inf, "+.inf": math.inf}
_MAX_VALUES = 1 << 20  # calibration matrices are tiny; refuse absurd sizes before allocating


class _Loader(yaml.SafeLoader):
    """PyYAML's safe loader that also builds OpenCV's ``!!opencv-matrix``."""


_Loader.add_constructor(
    "tag:yaml.org,2002:opencv-matrix",
    lambda loader, node: _matrix(loader.construct_mapping(node, deep=True)),
)


@contextmanager
def open_storage(path: Path):
    """The entries of a FileStorage file: ``{key: value}``, matrices as ``float64`` arrays.

    Raises :class:`CalibrationError` naming the file when it is missing or unreadable.
    """
    path = Path(path)
    text = read_text(path, "calibration", CalibrationError, "calibration file")
    try:
        entries = _parse_xml(text) if text.lstrip().startswith("<") else _parse_yaml(text)
    except (yaml.YAMLError, ElementTree.ParseError, ValueError, TypeError, RecursionError) as exc:
        reason = " ".join(str(exc).split())[:200]
        raise CalibrationError(
            f"{path}: not a readable OpenCV FileStorage file ({reason})"
        ) from None
    yield entries


@contextmanager
def write_storage(path: Path):
    """A ``cv2.FileStorage`` open for writing ``path``."""
    fs = cv2.FileStorage(str(path), cv2.FILE_STORAGE_WRITE)
    if not fs.isOpened():
        raise CalibrationError(f"{path}: cannot write")
    try:
        yield fs
    finally:
        fs.release()


def read_matrix(fs: dict, path: Path, key: str, sizes: tuple[int, ...], required: bool = True):
    """Read matrix ``key`` as a flat ``float64`` array whose size is one of ``sizes``."""
    value = fs.get(key)
    if value is None:
        if required:
            raise CalibrationError(f"{path}: missing entry {key!r}")
        return None
    if not isinstance(value, np.ndarray):
        raise CalibrationError(f"{path}: entry {key!r} is not a matrix")
    flat = value.ravel()
    if flat.size not in sizes:
        raise CalibrationError(f"{path}: entry {key!r} has {flat.size} values, expected {sizes}")
    return flat


def read_int(fs: dict, path: Path, key: str) -> int | None:
    """Integer entry ``key``, ``None`` when absent."""
    value = fs.get(key)
    if value is None:
        return None
    if isinstance(value, list) and len(value) == 1:  # XML keeps scalars as text tokens
        value = value[0]
    try:
        number = _number(value)
    except ValueError:
        number = math.nan
    if not (math.isfinite(number) and number == int(number)):
        raise CalibrationError(f"{path}: entry {key!r} must be an integer")
    return int(number)


def read_names(fs: dict, path: Path) -> list[str]:
    names = fs.get("names")
    if not isinstance(names, list):
        raise CalibrationError(f"{path}: missing the list 'names' of cameras")
    if not all(isinstance(name, str) and name for name in names) or len(set(names)) != len(names):
        raise CalibrationError(f"{path}: 'names' must hold distinct, non-empty camera names")
    return names


# ---------------------------------------------------------------------------- parsing
def _parse_yaml(text: str) -> dict:
    text = _DIRECTIVE.sub("", text, count=1)  # PyYAML does not know OpenCV's "%YAML:1.0"
    entries = yaml.load(text, Loader=_Loader)
    if not isinstance(entries, dict):
        raise ValueError("expected a map of entries at the top level")
    return entries


def _parse_xml(text: str) -> dict:
    root = ElementTree.fromstring(text)
    if root.tag != "opencv_storage":
        raise ValueError(f"the root element is <{root.tag}>, not <opencv_storage>")
    entries = {}
    for node in root:
        if node.get("type_id") == "opencv-matrix":
            fields = {child.tag: (child.text or "").split() for child in node}
            scalars = {k: v[0] if len(v) == 1 else v for k, v in fields.items() if k != "data"}
            entries[node.tag] = _matrix({**scalars, "data": fields.get("data", [])})
        else:
            entries[node.tag] = [token.strip('"') for token in (node.text or "").split()]
    return entries


def _matrix(fields) -> np.ndarray:
    """``(rows, cols * channels) float64`` from an opencv-matrix's rows, cols, dt and data."""
    if not isinstance(fields, dict) or not {"rows", "cols", "dt", "data"} <= set(fields):
        raise ValueError("an opencv-matrix needs rows, cols, dt and data")
    rows, cols = _count(fields["rows"], "rows"), _count(fields["cols"], "cols")
    depth = _DEPTH.match(fields["dt"]) if isinstance(fields["dt"], str) else None
    if depth is None:
        raise ValueError(f"opencv-matrix dt {fields['dt']!r} is not a type such as d or 3f")
    channels = int(depth.group(1) or 1)
    data = fields["data"] if isinstance(fields["data"], list) else [fields["data"]]
    if rows * cols * channels > _MAX_VALUES or len(data) != rows * cols * channels:
        raise ValueError(
            f"a {rows}x{cols} opencv-matrix of {channels} channel(s) has {len(data)} values"
        )
    return np.array([_number(v) for v in data], dtype=np.float64).reshape(rows, cols * channels)


def _count(value, name: str) -> int:
    number = _number(value)
    if not (0 <= number <= _MAX_VALUES and number == int(number)):
        raise ValueError(f"opencv-matrix {name} must be a count, got {value!r}")
    return int(number)


def _number(value) -> float:
    """A YAML/XML number (OpenCV writes NaN and infinity as ``.Nan``, ``.Inf``, ``-.Inf``)."""
    if isinstance(value, bool):
        raise ValueError(f"{value!r} is not a number")
    if not isinstance(value, (int, float, str)):
        raise ValueError(f"{value!r} is not a number")
    special = _SPECIAL.get(value.strip().lower()) if isinstance(value, str) else None
    try:
        return special if special is not None else float(value)
    except OverflowError:
        raise ValueError(f"{value!r} is out of range") from None
