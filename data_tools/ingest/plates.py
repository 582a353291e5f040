"""Each camera's background model for `mvcap ingest`: read from a plate image or an empty-room
video, checked against the camera, and shifted onto the take."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from data_tools.errors import CaptureError
from data_tools.files.images import read_image
from data_tools.ingest.background import (
    Background,
    align_background,
    background_from_frames,
    background_from_plate,
)
from data_tools.ingest.sources import PLATE_SUFFIXES, CameraSource
from data_tools.ingest.video import read_frames, video_info

_PLATE_SAMPLES = 60  # frames of a background video for its median and noise
_ALIGN_SAMPLES = 15  # frames of the take whose median is aligned with the plate


def aligned_background(source: CameraSource, frames: range) -> tuple[Background, np.ndarray]:
    """The camera's background model, shifted onto the take (see :func:`align_background`)
    as its frames ``frames`` show it."""
    video = source.video
    background = checked_background(source.name, source.background, video.width, video.height)
    picks = np.rint(np.linspace(frames.start, frames.stop - 1, min(_ALIGN_SAMPLES, len(frames))))
    take = [f for _, f in read_frames(video.path, picks.astype(int) + source.offset)]
    return align_background(background, np.stack(take))


def checked_background(camera: str, path: Path | None, width: int, height: int) -> Background:
    """The background model of ``camera`` from ``path``, of the camera's size."""
    background = load_background(camera, path)
    h, w = background.plate.shape[:2]
    if (w, h) != (width, height):
        raise CaptureError(
            f"{path}: background is {w}x{h} but camera {camera!r} is {width}x{height}"
        )
    return background


def load_background(camera: str, path: Path | None) -> Background:
    """The background model of ``camera`` from a plate image or a background video."""
    if path is None:
        raise CaptureError(
            f"camera {camera!r}: no background/{camera}.png or background video: masks need "
            "one (or put your own masks in masks/)"
        )
    if path.suffix.lower() in PLATE_SUFFIXES:
        plate = read_image(path, what="unreadable background plate")
        return background_from_plate(cv2.cvtColor(plate, cv2.COLOR_BGR2RGB))
    n = video_info(path).n_frames
    picks = np.unique(np.linspace(0, n - 1, min(n, _PLATE_SAMPLES)).astype(int))
    return background_from_frames(np.stack([f for _, f in read_frames(path, picks)]))
