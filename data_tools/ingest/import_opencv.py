"""Lay out a capture from per-camera folders of videos and OpenCV xml calibrations.

The layout of many calibration scripts and course recordings::

    SRC/<cam>/video.avi  SRC/<cam>/background.avi  SRC/<cam>/config.xml (or another pattern)
"""

from __future__ import annotations

import os
import shutil
from pathlib import Path

from checks.files import inside
from data_tools.errors import CaptureError
from data_tools.ingest.options import ImportOptions
from data_tools.ingest.video import find_video, video_info
from recon.calibration import read_opencv_xml, write_colmap_text
from recon.errors import CalibrationError

UNITS_PER_METRE = {"m": 1.0, "cm": 100.0, "mm": 1000.0}


def import_opencv(src: Path, out: Path, options: ImportOptions | None = None) -> list[str]:
    """Write ``out/calibration`` (COLMAP text, metres), ``out/videos``, ``out/background``.

    ``out`` must be new or empty (see :func:`data_tools.files.atomic.replaced_folder`).
    Returns the camera names: the sub-folders of ``src`` holding a ``<video>.*`` file.
    """
    src, out = Path(src), Path(out)
    options = options or ImportOptions()
    if options.units not in UNITS_PER_METRE:
        raise CaptureError(f"--units {options.units!r}: use one of {', '.join(UNITS_PER_METRE)}")
    if not src.is_dir():
        raise CaptureError(f"{src}: source folder not found")
    folders = [p for p in sorted(src.iterdir()) if p.is_dir() and find_video(p, options.video)]
    if not folders:
        raise CaptureError(f"{src}: no <camera>/{options.video}.<ext> folders")
    cameras = []
    for folder in folders:
        video = video_info(find_video(folder, options.video))
        calib = calibration_path(src, options.calibration, folder.name)
        try:
            cameras.append(
                read_opencv_xml(
                    calib, folder.name, video.width, video.height, UNITS_PER_METRE[options.units]
                )
            )
        except CalibrationError as exc:
            raise CaptureError(str(exc)) from None
        place(video.path, out / "videos" / f"{folder.name}{video.path.suffix}", options.link)
        background = find_video(folder, options.background)
        if background is not None:
            place(
                background, out / "background" / f"{folder.name}{background.suffix}", options.link
            )
    write_colmap_text(cameras, out / "calibration")
    return [cam.name for cam in cameras]


def calibration_path(src: Path, pattern: str, cam: str) -> Path:
    """``src / pattern`` with ``{cam}`` replaced by the camera name; a relative pattern must
    stay inside ``src`` (:func:`checks.files.inside`)."""
    try:
        relative = pattern.format(cam=cam)
    except (KeyError, IndexError, ValueError, AttributeError) as exc:
        raise CaptureError(
            f"--calibration {pattern!r}: not a path pattern ({type(exc).__name__}: {exc}); "
            "{cam} is the only placeholder"
        ) from None
    return inside(src, relative, CaptureError, f"--calibration {pattern!r}")


def place(source: Path, target: Path, link: bool) -> None:
    target.parent.mkdir(parents=True, exist_ok=True)
    if link:
        os.symlink(source.resolve(), target)
    else:
        shutil.copyfile(source, target)
