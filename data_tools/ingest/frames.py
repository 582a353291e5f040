"""`mvcap ingest`: decode a capture's videos into frames, make masks by background subtraction
or person segmentation, and record how each frame was made (:mod:`.record`)."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from data_tools.capture.load import INGEST_RECORDS, load_calibration, load_capture
from data_tools.capture.timing import CAPTURE_INFO, DEFAULT_FPS, FRAME_RATES, write_fps
from data_tools.errors import CaptureError
from data_tools.files import toml
from data_tools.files.atomic import remove_temporaries
from data_tools.files.digest import calibration_digest, file_digest
from data_tools.files.images import write_image
from data_tools.files.links import refuse_loops_in
from data_tools.files.lock import held
from data_tools.ingest.consistency import consistent_masks
from data_tools.ingest.masks import MaskOptions, foreground_mask
from data_tools.ingest.plates import aligned_background, checked_background
from data_tools.ingest.record import Plan, plan_frames, recorded
from data_tools.ingest.segmentation import person_mask, segmenter
from data_tools.ingest.sources import (
    CameraSource,
    camera_sources,
    check_in_step,
    common_frames,
    find_background,
)
from data_tools.ingest.video import VIDEO_SUFFIXES, read_frames, video_info

MASK_SOURCES = ("background", "segmentation")
_LISTED = 8
_EMPTY_HINT = {
    "background": "the subject is out of view, or check the plate and --threshold",
    "segmentation": "the model found nobody there",
}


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
        if self.start < 0:
            raise CaptureError(f"start {self.start}: must be >= 0 (a capture frame number)")
        if self.stop is not None and self.stop <= self.start:
            raise CaptureError(f"stop {self.stop}: must be above the first frame, {self.start}")
        if self.stride < 1:
            raise CaptureError(f"stride {self.stride}: must be >= 1 (every Nth frame)")


@dataclass(frozen=True)
class CameraReport:
    camera: str
    written: int
    kept: int
    plate_shift: tuple[float, float]
    noise: float


def ingest(root: Path, options: IngestOptions = IngestOptions(), log=print) -> list[CameraReport]:
    """Decode ``videos/`` into ``images/`` (frame id = capture frame number) and make ``masks/``.

    A frame is kept while its record says it was made as it would be now (:mod:`.record`);
    each file is written atomically and the record last, so an interrupted ingest resumes
    where it stopped. A capture without videos gets masks for the images it has.
    """
    root = Path(root)
    if not (root / "videos").is_dir() and not (root / "images").is_dir():
        raise CaptureError(f"{root}: nothing to ingest: no videos/ and no images/")
    for folder in (root, root / "images", root / "masks"):
        refuse_loops_in(folder)
    with held(root, f"{root}: another `mvcap ingest` is writing here; wait for it"):
        for name in ("images", "masks"):
            for folder in sorted((root / name).glob("*/")) if (root / name).is_dir() else []:
                remove_temporaries(folder)
        remove_temporaries(root / INGEST_RECORDS)
        if options.masks_from == "segmentation":
            segmenter()  # the model loads, or its one line, before anything is written
        if (root / "videos").is_dir():
            return _ingest_videos(root, options, log)
        return _mask_images(root, options, log)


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
    if options.masks_from == "segmentation":
        backgrounds, shifts = (None,) * len(sources), ((0.0, 0.0),) * len(sources)
        log("ingest: masks by person segmentation (MediaPipe Pose), no background plate")
    else:
        backgrounds, shifts = zip(*(aligned_background(s, frames) for s in sources))
        for source, (dx, dy) in zip(sources, shifts):
            log(f"ingest: {source.name}: background plate shifted by ({dx:+.2f}, {dy:+.2f}) px")
    wanted = _videos_made(cameras, sources, shifts, frames, options)
    names = [cam.name for cam in cameras]

    def outputs(frame: str) -> list[str]:
        return [f"{kind}/{cam}/{frame}.png" for kind in ("images", "masks") for cam in names]

    plan = plan_frames(root, wanted, outputs, options.force)
    _declare_rate(root, sources, log)
    readers = [read_frames(s.video.path, [int(f) + s.offset for f in plan.todo]) for s in sources]
    empty = []
    for frame, decoded in zip(plan.todo, zip(*readers)):
        images = [image for _, image in decoded]
        masks = _frame_masks(cameras, images, backgrounds, options)
        with recorded(root, frame, wanted[frame], outputs(frame)):
            for cam, image, mask in zip(names, images, masks):
                write_image(root / "images" / cam / f"{frame}.png", image)
                empty += _write_mask(root, cam, frame, mask)
    _say_done(log, plan, empty, "", options.masks_from)
    noise = [float(np.median(b.noise)) if b is not None else 0.0 for b in backgrounds]
    return [
        CameraReport(s.name, len(plan.todo), plan.kept, tuple(shift), n)
        for s, shift, n in zip(sources, shifts, noise)
    ]


def _mask_images(root: Path, options: IngestOptions, log) -> list[CameraReport]:
    """Masks for a capture that already has images/ (and background plates)."""
    capture = load_capture(root, images_only=True)
    cameras = list(capture.cameras)
    backgrounds = [None] * len(cameras)
    plates = [{}] * len(cameras)
    for i, cam in enumerate(cameras if options.masks_from == "background" else ()):
        path = find_background(root, cam.name)
        backgrounds[i] = checked_background(cam.name, path, cam.width, cam.height)
        plates[i] = {"background": file_digest(path)}
    common = _masks_made(cameras, options)
    wanted = {
        frame: common
        | {
            "cameras": {
                cam.name: {"image": file_digest(capture.image_paths[cam.name][frame])} | plate
                for cam, plate in zip(cameras, plates)
            }
        }
        for frame in capture.frames
    }

    def outputs(frame: str) -> list[str]:
        return [f"masks/{cam.name}/{frame}.png" for cam in cameras]

    plan = plan_frames(root, wanted, outputs, options.force)
    empty = []
    for frame in plan.todo:
        images = [capture.image(cam.name, frame) for cam in cameras]
        masks = _frame_masks(cameras, images, backgrounds, options)
        with recorded(root, frame, wanted[frame], outputs(frame)):
            for cam, mask in zip(cameras, masks):
                empty += _write_mask(root, cam.name, frame, mask)
    _say_done(log, plan, empty, "masks of ", options.masks_from)
    return [
        CameraReport(
            cam.name,
            len(plan.todo),
            plan.kept,
            (0.0, 0.0),
            float(np.median(b.noise)) if b is not None else 0.0,
        )
        for cam, b in zip(cameras, backgrounds)
    ]


def _videos_made(cameras, sources, shifts, frames: range, options: IngestOptions) -> dict:
    """Frame id -> how its files are made from the videos (:mod:`.record`)."""
    common = _masks_made(cameras, options)
    per_camera = [
        {"video": file_digest(s.video.path), "offset": s.offset} | _plate_made(s, shift, options)
        for s, shift in zip(sources, shifts)
    ]
    return {
        f"{f:06d}": common
        | {
            "cameras": {
                s.name: c | {"video_frame": f + s.offset} for s, c in zip(sources, per_camera)
            }
        }
        for f in frames
    }


def _masks_made(cameras, options: IngestOptions) -> dict:
    """What every frame's masks depend on beside the cameras' own inputs."""
    return {
        "masks": {
            "method": options.masks_from,
            "options": toml.to_dict(options.masks),
            "consistency": options.consistency,
        },
        "calibration": calibration_digest(cameras),
    }


def _plate_made(source: CameraSource, shift, options: IngestOptions) -> dict:
    if options.masks_from != "background":
        return {}
    return {"background": file_digest(source.background), "plate_shift": [float(v) for v in shift]}


def _frame_masks(cameras, images, backgrounds, options: IngestOptions) -> list[np.ndarray]:
    """Masks of one frame in every camera, made consistent across views."""
    if options.masks_from == "segmentation":
        masks = [person_mask(image, options.masks) for image in images]
    else:
        masks = [foreground_mask(im, bg, options.masks) for im, bg in zip(images, backgrounds)]
    return consistent_masks(cameras, masks) if options.consistency else masks


def _write_mask(root: Path, camera: str, frame: str, mask: np.ndarray) -> list[str]:
    """Write the mask; ``["cam frame"]`` when it holds no foreground, else ``[]``."""
    write_image(root / "masks" / camera / f"{frame}.png", mask.astype(np.uint8) * 255)
    return [] if mask.any() else [f"{camera} {frame}"]


def _say_done(log, plan: Plan, empty: list[str], what: str, masks_from: str) -> None:
    log(f"ingest: {what}{len(plan.todo)} frames written, {plan.kept} already there")
    if plan.remade:
        why = next(iter(plan.remade.values()))
        log(f"ingest: {len(plan.remade)} of them made again: {why}")
    if empty:
        listed = ", ".join(empty[:_LISTED]) + (
            f", ... ({len(empty)} in all)" if len(empty) > _LISTED else ""
        )
        log(
            f"ingest: {len(empty)} mask(s) with no foreground (recon leaves that camera out of "
            f"its frame; {_EMPTY_HINT[masks_from]}): {listed}"
        )


def _declare_rate(root: Path, sources: list[CameraSource], log) -> None:
    """capture.json's frame rate from the videos' containers (frame ids are video frame
    numbers, so a --stride spaces them and needs no correction here)."""
    if not all(FRAME_RATES.holds(s.video.fps) for s in sources):
        log(
            "ingest: a video declares no frame rate of 0.1-10000 fps: capture.json not written "
            f"({DEFAULT_FPS:g} fps assumed)"
        )
        return
    rates = np.array([s.video.fps for s in sources])
    fps = float(np.median(rates))
    if np.ptp(rates) > 0.01 * fps:
        listed = ", ".join(f"{s.name} {s.video.fps:g}" for s in sources)
        log(f"ingest: the videos' frame rates differ ({listed}): {fps:g} fps declared")
    write_fps(root, fps)
    log(f"ingest: {fps:g} frames per second ({root / CAPTURE_INFO})")


def _video_sizes(root: Path) -> dict[str, tuple[int, int]]:
    videos = [p for p in sorted((root / "videos").iterdir()) if p.suffix.lower() in VIDEO_SUFFIXES]
    if not videos:
        raise CaptureError(f"{root / 'videos'}: no videos ({', '.join(VIDEO_SUFFIXES)})")
    return {p.stem: (info.width, info.height) for p in videos for info in [video_info(p)]}
