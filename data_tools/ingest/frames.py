"""`mvcap ingest`: decode a capture's videos into frames, make masks by background subtraction."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np

from data_tools.capture.load import IMAGE_SUFFIXES, load_calibration, load_capture
from data_tools.capture.timing import CAPTURE_INFO, write_fps
from data_tools.errors import CaptureError
from data_tools.files.atomic import remove_temporaries
from data_tools.files.images import read_image, write_image
from data_tools.files.links import refuse_loops_in
from data_tools.ingest.background import (
    Background,
    align_background,
    background_from_frames,
    background_from_plate,
)
from data_tools.ingest.consistency import consistent_masks
from data_tools.ingest.masks import MaskOptions, foreground_mask
from data_tools.ingest.segmentation import person_mask
from data_tools.ingest.sources import (
    PLATE_SUFFIXES,
    CameraSource,
    camera_sources,
    check_in_step,
    common_frames,
    find_background,
)
from data_tools.ingest.video import VIDEO_SUFFIXES, read_frames, video_info

MASK_SOURCES = ("background", "segmentation")
_PLATE_SAMPLES = 60  # frames of a background video for its median and noise
_ALIGN_SAMPLES = 15  # frames of the take whose median is aligned with the plate


@dataclass(frozen=True)
class IngestOptions:
    """Attributes: ``start``/``stop``/``stride`` select capture frames (stop exclusive);
    ``offsets``: ``{camera: k}``, video frame = capture frame + k; ``consistency``: drop mask
    components the other views do not support (:mod:`data_tools.ingest.consistency`);
    ``force``: rewrite files that exist; ``masks_from``: ``background`` (subtraction of an
    empty-room plate or video) or ``segmentation`` (a person-segmentation model, no plate:
    :mod:`data_tools.ingest.segmentation`)."""

    start: int = 0
    stop: int | None = None
    stride: int = 1
    offsets: dict = field(default_factory=dict)
    masks: MaskOptions = field(default_factory=MaskOptions)
    consistency: bool = True
    force: bool = False
    masks_from: str = "background"

    def __post_init__(self):
        if self.masks_from not in MASK_SOURCES:
            raise CaptureError(
                f"masks {self.masks_from!r}: expected one of {', '.join(MASK_SOURCES)}"
            )


@dataclass(frozen=True)
class CameraReport:
    camera: str
    written: int
    kept: int
    plate_shift: tuple[float, float]
    noise: float


def ingest(root: Path, options: IngestOptions = IngestOptions(), log=print) -> list[CameraReport]:
    """Decode ``videos/`` into ``images/`` (frame id = capture frame number) and make ``masks/``.

    Files that exist are kept unless ``options.force``; each file is written atomically, so an
    interrupted ingest resumes where it stopped. A capture without videos gets masks for the
    images it has.
    """
    root = Path(root)
    for folder in (root, root / "images", root / "masks"):
        refuse_loops_in(folder)
    for name in ("images", "masks"):
        for folder in sorted((root / name).glob("*/")) if (root / name).is_dir() else []:
            remove_temporaries(folder)
    if (root / "videos").is_dir():
        return _ingest_videos(root, options, log)
    if (root / "images").is_dir():
        return _mask_images(root, options, log)
    raise CaptureError(f"{root}: nothing to ingest: no videos/ and no images/")


def _ingest_videos(root: Path, options: IngestOptions, log) -> list[CameraReport]:
    cameras, _ = load_calibration(root, _video_sizes(root))
    sources = camera_sources(root, [c.name for c in cameras], options.offsets)
    check_in_step(sources, options.stop)
    for cam, source in zip(cameras, sources):
        video = source.video
        if (video.width, video.height) != (cam.width, cam.height):
            raise CaptureError(
                f"{video.path}: video is {video.width}x{video.height} but camera {cam.name!r} "
                f"is calibrated for {cam.width}x{cam.height}"
            )
    frames = common_frames(sources, options.start, options.stop, options.stride)
    log(
        f"ingest: {len(sources)} cameras, frames {frames.start}..{frames.stop - 1} step "
        f"{frames.step} ({len(frames)} frames)"
    )
    _declare_rate(root, sources, log)
    if options.masks_from == "segmentation":
        backgrounds, shifts = (None,) * len(sources), ((0.0, 0.0),) * len(sources)
        log("ingest: masks by person segmentation (MediaPipe Pose), no background plate")
    else:
        backgrounds, shifts = zip(*(_aligned_background(s, frames) for s in sources))
    for source, (dx, dy) in zip(sources, shifts if backgrounds[0] is not None else ()):
        log(f"ingest: {source.name}: background plate shifted by ({dx:+.2f}, {dy:+.2f}) px")
    todo = [f for f in frames if options.force or not _done(root, cameras, f)]
    readers = [read_frames(s.video.path, [f + s.offset for f in todo]) for s in sources]
    for frame, decoded in zip(todo, zip(*readers)):
        images = [image for _, image in decoded]
        _write_frame(root, cameras, f"{frame:06d}", images, backgrounds, options, True)
    log(f"ingest: {len(todo)} frames written, {len(frames) - len(todo)} already there")
    noise = [float(np.median(b.noise)) if b is not None else 0.0 for b in backgrounds]
    return [
        CameraReport(s.name, len(todo), len(frames) - len(todo), tuple(shift), n)
        for s, shift, n in zip(sources, shifts, noise)
    ]


def _declare_rate(root: Path, sources: list[CameraSource], log) -> None:
    """capture.json's frame rate from the videos' containers (frame ids are video frame
    numbers, so a --stride spaces them and needs no correction here)."""
    rates = np.array([s.video.fps for s in sources])
    if not np.all(np.isfinite(rates) & (rates > 0)):
        log("ingest: a video declares no frame rate: capture.json not written (25 fps assumed)")
        return
    fps = float(np.median(rates))
    if np.ptp(rates) > 0.01 * fps:
        listed = ", ".join(f"{s.name} {s.video.fps:g}" for s in sources)
        log(f"ingest: the videos' frame rates differ ({listed}): {fps:g} fps declared")
    write_fps(root, fps)
    log(f"ingest: {fps:g} frames per second ({root / CAPTURE_INFO})")


def _aligned_background(source: CameraSource, frames: range) -> tuple[Background, np.ndarray]:
    """The camera's background model, shifted onto the take (see :func:`align_background`)."""
    background = load_background(source.name, source.background)
    video = source.video
    _check_background(source.background, background, source.name, video.width, video.height)
    picks = np.rint(np.linspace(frames.start, frames.stop - 1, min(_ALIGN_SAMPLES, len(frames))))
    take = [f for _, f in read_frames(video.path, picks.astype(int) + source.offset)]
    return align_background(background, np.stack(take))


def _mask_images(root: Path, options: IngestOptions, log) -> list[CameraReport]:
    """Masks for a capture that already has images/ and background plates."""
    capture = load_capture(root)
    cameras = list(capture.cameras)
    backgrounds = [None] * len(cameras)
    for i, cam in enumerate(cameras if options.masks_from == "background" else ()):
        path = find_background(root, cam.name)
        backgrounds[i] = load_background(cam.name, path)
        _check_background(path, backgrounds[i], cam.name, cam.width, cam.height)
    todo = [f for f in capture.frames if options.force or not _done(root, cameras, int(f))]
    for frame in todo:
        images = [capture.image(cam.name, frame) for cam in cameras]
        _write_frame(root, cameras, frame, images, backgrounds, options, False)
    log(f"ingest: masks of {len(todo)} frames written, {len(capture.frames) - len(todo)} there")
    return [
        CameraReport(
            cam.name,
            len(todo),
            len(capture.frames) - len(todo),
            (0.0, 0.0),
            float(np.median(b.noise)) if b is not None else 0.0,
        )
        for cam, b in zip(cameras, backgrounds)
    ]


def _write_frame(root, cameras, frame: str, images, backgrounds, options, with_images) -> None:
    """Masks of one frame in every camera, made consistent across views, then the files."""
    if options.masks_from == "segmentation":
        masks = [person_mask(image, options.masks) for image in images]
    else:
        masks = [foreground_mask(im, bg, options.masks) for im, bg in zip(images, backgrounds)]
    if options.consistency:
        masks = consistent_masks(cameras, masks)
    for cam, image, mask in zip(cameras, images, masks):
        if with_images:
            write_image(root / "images" / cam.name / f"{frame}.png", image)
        write_image(root / "masks" / cam.name / f"{frame}.png", mask.astype(np.uint8) * 255)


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


def _check_background(path: Path, background: Background, camera: str, width, height) -> None:
    h, w = background.plate.shape[:2]
    if (w, h) != (width, height):
        raise CaptureError(
            f"{path}: background is {w}x{h} but camera {camera!r} is {width}x{height}"
        )


def _done(root: Path, cameras, frame: int) -> bool:
    """Every camera has the frame's image and mask (each file is written whole or not at all)."""
    name = f"{frame:06d}"
    return all(
        (root / "masks" / cam.name / f"{name}.png").exists()
        and any((root / "images" / cam.name / f"{name}{s}").exists() for s in IMAGE_SUFFIXES)
        for cam in cameras
    )


def _video_sizes(root: Path) -> dict[str, tuple[int, int]]:
    videos = [p for p in sorted((root / "videos").iterdir()) if p.suffix.lower() in VIDEO_SUFFIXES]
    if not videos:
        raise CaptureError(f"{root / 'videos'}: no videos ({', '.join(VIDEO_SUFFIXES)})")
    return {p.stem: (info.width, info.height) for p in videos for info in [video_info(p)]}
