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
    "keypoints.weight": "--keypoint-weight",
    "exclude": "--exclude",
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
        field = re.match(r"[a-z_.]+[a-z_]", message)
        if field and field.group() in FLAG_OF_FIELD:
            message = FLAG_OF_FIELD[field.group()] + message[field.end() :]
        raise CaptureError(message) from None


def add_exclude_flag(p) -> None:
    """``--exclude``: cameras held out of the step (`mvcap recon`, `track`, `run`)."""
    p.add_argument(
        "--exclude",
        metavar="CAM[,CAM]",
        help="cameras to hold out of the reconstruction and the tracker, to judge the result "
        "in them (mvcap eval OUT --keypoints); recorded in OUT/config.toml [cameras]",
    )


def camera_selection(args, base=None):
    """``base`` (default: none held out) with ``--exclude`` applied."""
    from data_tools.capture.selection import CameraSelection, parse_cameras

    names = parse_cameras(args.exclude)
    base = base or CameraSelection()
    with named_by_flags():
        return base if names is None else CameraSelection(names)


def given(values: dict) -> dict:
    """The entries of ``values`` that are not ``None`` (the flags that were given)."""
    return {key: value for key, value in values.items() if value is not None}
