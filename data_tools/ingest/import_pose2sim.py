"""Lay out a capture from a Pose2Sim project: ``videos/<cam>.*`` and a TOML calibration.

Pose2Sim's calibration names cameras by table (``int_cam01_img``); each is matched to the video
whose stem its name contains (``cam01``). A video a few pixels smaller than its calibration
(the Pose2Sim demo: 1080 px wide videos of 1088 px calibrations) is the encoder's cropping: H.264
codes whole 16-pixel macroblocks and crops the picture it shows at the right and bottom, so the
pixel grid keeps its origin and K holds as it is; the camera takes the video's size and the
importer says so. A larger difference, or a video larger than calibrated, is refused.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

from checks.files import inside
from data_tools.errors import CaptureError
from data_tools.ingest.import_opencv import place
from data_tools.ingest.video import VIDEO_SUFFIXES, video_info
from recon.calibration import read_pose2sim_toml, write_colmap_text
from recon.camera import Camera
from recon.errors import CalibrationError

CODED_PADDING = 16  # pixels: a macroblock, the most an encoder crops from the coded frame


def import_pose2sim(
    src: Path, out: Path, calibration: str = "Calib_scene.toml", link: bool = False
) -> tuple[list[str], list[str]]:
    """Write ``out/calibration`` (COLMAP text, metres) and ``out/videos``; returns the camera
    names (the videos' stems) and one note per camera whose size was taken from its video."""
    src, out = Path(src), Path(out)
    path = inside(src, calibration, CaptureError, f"--calibration {calibration!r}")
    try:
        cameras = read_pose2sim_toml(path)
    except CalibrationError as exc:
        raise CaptureError(str(exc)) from None
    videos = _videos(src / "videos")
    placed, notes = [], []
    for stem, path in videos.items():
        matches = [cam for cam in cameras if stem in cam.name]
        if len(matches) != 1:
            names = ", ".join(cam.name for cam in cameras)
            raise CaptureError(
                f"{path}: {len(matches)} calibrated cameras have {stem!r} in their name ({names})"
            )
        info = video_info(path)
        camera, note = fitted_to_video(replace(matches[0], name=stem), info.width, info.height)
        placed.append(camera)
        notes += [note] if note else []
        place(path, out / "videos" / path.name, link)
    write_colmap_text(placed, out / "calibration")
    return [cam.name for cam in placed], notes


def fitted_to_video(camera: Camera, width: int, height: int) -> tuple[Camera, str | None]:
    """The camera with the video's size where the video is the calibrated frame cropped at
    the right or bottom by less than a macroblock, and the note saying so."""
    if (width, height) == (camera.width, camera.height):
        return camera, None
    short = (camera.width - width, camera.height - height)
    if not all(0 <= s < CODED_PADDING for s in short):
        raise CaptureError(
            f"camera {camera.name!r}: the video is {width}x{height}, the calibration "
            f"{camera.width}x{camera.height}: not a cropped coded frame; recalibrate"
        )
    note = (
        f"{camera.name}: video {width}x{height}, calibrated {camera.width}x{camera.height}: "
        "taken as the coded frame cropped at the right/bottom (K unchanged)"
    )
    return replace(camera, width=width, height=height), note


def _videos(folder: Path) -> dict[str, Path]:
    if not folder.is_dir():
        raise CaptureError(f"{folder}: no videos folder")
    found = {p.stem: p for p in sorted(folder.iterdir()) if p.suffix.lower() in VIDEO_SUFFIXES}
    if not found:
        raise CaptureError(f"{folder}: no videos ({', '.join(VIDEO_SUFFIXES)})")
    return found
