"""Options built from flags over a base: the flags that were given, and their errors.

Options classes validate their own values and name the field in their errors
(``voxel -1.0: expected metres ...``); built from flags, the error names the flag instead
(``--voxel -1.0: ...``).
"""

from __future__ import annotations

import re
from collections.abc import Iterator
from contextlib import contextmanager

from data_tools.errors import CaptureError
from recon.errors import ReconError
from tracking.errors import TrackingError

# field named in an options class's error -> the flag that sets it
FLAG_OF_FIELD = {
    "voxel": "--voxel",
    "max_misses": "--max-misses",
    "frames": "--frames",
    "fps": "--fps",
    "alpha_c": "--alpha-c",
    "tau_c": "--tau-c",
    "alpha_p": "--alpha-p",
    "tau_p": "--tau-p",
    "max_iteration": "--max-iterations",
    "complete_within": "--complete-within",
    "wrong_beyond": "--wrong-beyond",
    "threshold": "--threshold",
    "shadow_min": "--shadow-min",
    "start": "--start",
    "stop": "--stop",
    "stride": "--stride",
}


@contextmanager
def named_by_flags() -> Iterator[None]:
    """Re-raise an options class's error with the field replaced by its flag."""
    try:
        yield
    except (CaptureError, ReconError, TrackingError) as exc:
        message = str(exc)
        field = re.match(r"[a-z_]+", message)
        if field and field.group() in FLAG_OF_FIELD:
            message = FLAG_OF_FIELD[field.group()] + message[field.end() :]
        raise CaptureError(message) from None


def given(values: dict) -> dict:
    """The entries of ``values`` that are not ``None`` (the flags that were given)."""
    return {key: value for key, value in values.items() if value is not None}
