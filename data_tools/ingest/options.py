"""The importers' options, light enough for `mvcap import-opencv --help` to show their defaults."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class ImportOptions:
    """Attributes:
    calibration: path of each camera's xml relative to the source, ``{cam}`` for its name.
    video, background: file stems of the take and of the empty-scene video in each folder.
    units: unit of the calibration's translations (``mm`` for board squares in millimetres).
    link: symlink the videos instead of copying them.
    """

    calibration: str = "{cam}/config.xml"
    video: str = "video"
    background: str = "background"
    units: str = "mm"
    link: bool = False
