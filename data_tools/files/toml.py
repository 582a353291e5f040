"""Options objects to and from TOML: every parameter of a run in one file.

Options are frozen dataclasses (nested ones become TOML tables). Reading checks each key
against the dataclass and each value against the field's type, so a typo or a wrong type is a
one-line error naming the key, not a silent default.
"""

from __future__ import annotations

import dataclasses
import types
import typing
from pathlib import Path

from checks.files import read_text
from data_tools.errors import CaptureError
from recon.errors import ReconError
from tracking.errors import TrackingError

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10
    import tomli as tomllib

_SCALARS = (bool, int, float, str)


def to_dict(options) -> dict:
    """A dataclass as nested dicts of TOML values (``None`` fields are left out)."""
    out = {}
    for f in dataclasses.fields(options):
        value = getattr(options, f.name)
        if dataclasses.is_dataclass(value):
            out[f.name] = to_dict(value)
        elif isinstance(value, dict):
            out[f.name] = dict(value)
        elif isinstance(value, tuple):
            out[f.name] = list(value)
        elif value is not None:
            out[f.name] = value
    return out


def from_dict(cls, data: dict, where: str = ""):
    """An instance of dataclass ``cls`` from ``data``; missing keys keep their defaults.

    Errors name the dotted key under ``where`` (``""``: the top-level table), e.g.
    ``recon.hull.voxel: expected float or str, got true``.
    """
    if not isinstance(data, dict):
        raise CaptureError(f"{where or 'config'}: expected a table")
    fields = {f.name: f for f in dataclasses.fields(cls)}
    hints = typing.get_type_hints(cls)
    unknown = sorted(set(data) - set(fields))
    if unknown:
        raise CaptureError(
            f"{where or 'config'}: unknown key {unknown[0]!r} (known: {', '.join(fields)})"
        )
    values = {}
    for name, value in data.items():
        key = f"{where}.{name}" if where else name
        table_type = _table_type(hints[name])
        if table_type is not None and isinstance(value, dict):
            values[name] = from_dict(table_type, value, key)
        elif dataclasses.is_dataclass(hints[name]):
            raise CaptureError(f"{key}: expected a table")
        else:
            values[name] = _checked(value, hints[name], key)
    try:
        return cls(**values)
    except (ValueError, TypeError, CaptureError, ReconError, TrackingError) as exc:
        raise CaptureError(f"{where or 'config'}: {exc}") from None


def read_toml(path: Path) -> dict:
    """The tables of a TOML file; a missing, special, oversized, malformed or too deeply
    nested file is a one-line error."""
    path = Path(path)
    text = read_text(path, "configuration", CaptureError, "configuration file")
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise CaptureError(f"{path}: invalid TOML ({exc})") from None
    except RecursionError:
        raise CaptureError(f"{path}: invalid TOML: nested too deeply to read") from None


def dumps(data: dict) -> str:
    """TOML text of nested dicts whose leaves are scalars or lists of scalars (tomli-w: strings
    with newlines, NaN and keys that need quotes come out as TOML that reads back the same)."""
    import tomli_w

    try:
        return tomli_w.dumps(data)
    except TypeError as exc:
        raise CaptureError(f"cannot write to TOML: {exc}") from None


def _table_type(hint):
    """The dataclass a field holds (``X`` or ``X | None``), or ``None`` for a plain value."""
    if dataclasses.is_dataclass(hint):
        return hint
    tables = [t for t in _allowed_types(hint) if dataclasses.is_dataclass(t)]
    return tables[0] if len(tables) == 1 else None


def _checked(value, hint, key: str):
    allowed = _allowed_types(hint)
    if isinstance(value, bool) and bool not in allowed:
        raise CaptureError(f"{key}: expected {_names(allowed)}, got {value!r}")
    if (
        isinstance(value, int)
        and not isinstance(value, bool)
        and float in allowed
        and int not in allowed
    ):
        return float(value)
    if isinstance(value, list) and (tuple in allowed or list in allowed):
        return tuple(value) if tuple in allowed else value
    if isinstance(value, dict) and dict in allowed:
        return value
    if not isinstance(value, tuple(t for t in allowed if isinstance(t, type))):
        raise CaptureError(f"{key}: expected {_names(allowed)}, got {value!r}")
    return value


def _allowed_types(hint) -> set:
    origin = typing.get_origin(hint)
    if origin in (typing.Union, types.UnionType):
        return set().union(*(_allowed_types(arg) for arg in typing.get_args(hint)))
    if origin is not None:
        return {origin}
    return {hint}


def _names(types_: set) -> str:
    return " or ".join(
        sorted(getattr(t, "__name__", str(t)) for t in types_ if t is not type(None))
    )
