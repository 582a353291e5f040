"""What differs between two records of how something was made (nested dicts of options and
digests, as config.toml and the ingest records hold them): the dotted keys, and the words for
them (``hull.voxel: 0.03 before, 0.05 now``)."""

from __future__ import annotations

import re

_SHOWN = 3  # keys named in a description; the others are counted
_DIGEST = re.compile(r"^[0-9a-f]{64}$")


def differences(earlier: dict, now: dict, ignored: tuple[str, ...] = ()) -> list[str]:
    """Dotted keys whose values differ between two nested dicts (a key one of them lacks
    differs), but for ``ignored``; in the order of ``now``, then the keys only ``earlier``
    has."""
    flat_a, flat_b = flatten(earlier), flatten(now)
    keys = [*flat_b, *(k for k in flat_a if k not in flat_b)]
    return [k for k in keys if k not in ignored and flat_a.get(k, "-") != flat_b.get(k, "-")]


def described(keys: list[str], earlier: dict, now: dict) -> str:
    """``"a.b: 1 before, 2 now, c: ..."`` for the first keys, ``and N more`` for the rest
    (``-``: the key is absent)."""
    flat_a, flat_b = flatten(earlier), flatten(now)
    shown = ", ".join(
        f"{key}: {_short(flat_a.get(key, '-'))} before, {_short(flat_b.get(key, '-'))} now"
        for key in keys[:_SHOWN]
    )
    return shown + (f" and {len(keys) - _SHOWN} more" if len(keys) > _SHOWN else "")


def flatten(table: dict, prefix: str = "") -> dict:
    """``{"a": {"b": 1}}`` to ``{"a.b": 1}``."""
    flat = {}
    for key, value in table.items():
        if isinstance(value, dict):
            flat |= flatten(value, f"{prefix}{key}.")
        else:
            flat[f"{prefix}{key}"] = value
    return flat


def _short(value) -> str:
    """The value as Python writes it, numbers to 6 digits, a SHA-256 digest to its first 8."""
    if isinstance(value, str) and _DIGEST.match(value):
        return f"sha256 {value[:8]}"
    if isinstance(value, float):
        return f"{value:.6g}"
    if isinstance(value, list):
        return f"[{', '.join(_short(v) for v in value)}]"
    return repr(value)
