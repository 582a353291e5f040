"""The capture directory (see ``docs/capture-format.md``): load, validate, read images and masks."""

from __future__ import annotations

import re
from dataclasses import dataclass, replace
from pathlib import Path

import cv2
import numpy as np

from checks.files import inside
from data_tools.capture.timing import DEFAULT_FPS, read_fps
from data_tools.errors import CaptureError
from data_tools.files.images import read_image
from data_tools.files.links import refuse_loops_in
from data_tools.files.skeleton import read_skeleton
from recon.calibration import read_colmap, read_easymocap
from recon.calibration.common import image_size
from recon.camera import Camera
from recon.errors import CalibrationError
from tracking.skeleton import Skeleton

IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg")
# CAP/ingest/<frame>.json: how `mvcap ingest` made a frame; <frame>.pending while it writes it
INGEST_RECORDS = "ingest"
PENDING = ".pending"
_FRAME_RE = re.compile(r"^(\d+)$")
_MAX_LISTED = 8


@dataclass(frozen=True, eq=False)
class Capture:
    """A validated capture.

    Attributes:
        root: the capture directory.
        cameras: the calibrated cameras, sorted by name.
        frames: frame ids (zero-padded integers as strings), in time order.
        calibration_source: ``"colmap"`` or ``"easymocap"``.
        skeleton: the skeleton at the first frame, or ``None`` without ``skeleton.json``.
        declared_fps: frame numbers per second from ``capture.json``, ``None`` without one
            (:mod:`data_tools.capture.timing`); :attr:`fps` gives the rate to use.
        pending: frames left out because `mvcap ingest` is writing them, or was killed while
            it did (``CAP/ingest/<frame>.pending``).
    """

    root: Path
    cameras: tuple[Camera, ...]
    frames: tuple[str, ...]
    calibration_source: str
    skeleton: Skeleton | None
    image_paths: dict[str, dict[str, Path]]
    mask_paths: dict[str, dict[str, Path]] | None
    declared_fps: float | None = None
    pending: tuple[str, ...] = ()

    @property
    def fps(self) -> float:
        """Frame numbers per second: the declared rate, else the default 25."""
        return DEFAULT_FPS if self.declared_fps is None else self.declared_fps

    @property
    def camera_names(self) -> list[str]:
        return [cam.name for cam in self.cameras]

    @property
    def has_masks(self) -> bool:
        return self.mask_paths is not None

    @property
    def ground_truth(self) -> Path | None:
        path = self.root / "ground_truth"
        return path if path.is_dir() else None

    def without(self, names: tuple[str, ...] | list[str]) -> Capture:
        """The capture without the cameras ``names`` (held out of every step, to score the
        result in them); at least two cameras must stay."""
        unknown = [name for name in names if name not in self.camera_names]
        if unknown:
            raise CaptureError(
                f"exclude {','.join(unknown)}: no such camera ({', '.join(self.camera_names)})"
            )
        if not names:
            return self
        kept = tuple(cam for cam in self.cameras if cam.name not in names)
        if len(kept) < 2:
            raise CaptureError(f"exclude {','.join(names)}: leaves {len(kept)} camera, need two")
        masks = self.mask_paths

        def keep(table: dict) -> dict:
            return {name: files for name, files in table.items() if name not in names}

        return replace(
            self,
            cameras=kept,
            image_paths=keep(self.image_paths),
            mask_paths=None if masks is None else keep(masks),
        )

    def camera(self, name: str) -> Camera:
        for cam in self.cameras:
            if cam.name == name:
                return cam
        raise CaptureError(f"{self.root}: no camera named {name!r}")

    def image(self, camera: str, frame: str) -> np.ndarray:
        """``(H, W, 3) uint8`` RGB image of ``camera`` at ``frame``."""
        path = self._path(self.image_paths, camera, frame)
        image = read_image(path)
        self._check_size(path, camera, image)
        return cv2.cvtColor(image, cv2.COLOR_BGR2RGB)

    def mask(self, camera: str, frame: str) -> np.ndarray:
        """``(H, W) bool`` foreground mask (pixel value > 127)."""
        return self.mask_levels(camera, frame) > 127

    def mask_levels(self, camera: str, frame: str) -> np.ndarray:
        """``(H, W) uint8`` grey levels of the mask file, as stored."""
        if self.mask_paths is None:
            raise CaptureError(f"{self.root}: the capture has no masks/ (run `mvcap ingest`)")
        path = self._path(self.mask_paths, camera, frame)
        mask = read_image(path, grey=True)
        self._check_size(path, camera, mask)
        return mask

    def _path(self, table: dict, camera: str, frame: str) -> Path:
        try:
            return table[camera][frame]
        except KeyError:
            raise CaptureError(
                f"{self.root}: no file for camera {camera!r}, frame {frame!r}"
            ) from None

    def _check_size(self, path: Path, camera: str, image: np.ndarray) -> None:
        cam = self.camera(camera)
        if image.shape[:2] != (cam.height, cam.width):
            raise CaptureError(
                f"{path}: image is {image.shape[1]}x{image.shape[0]} but camera {camera!r} is "
                f"calibrated for {cam.width}x{cam.height}"
            )


def load_capture(root: Path, with_skeleton: bool = True, images_only: bool = False) -> Capture:
    """Load and validate a capture directory, failing with one line that names the file;
    without ``with_skeleton`` its skeleton.json is not read (``mvcap skeleton --force``
    replaces one that may be broken). The frames `mvcap ingest` has not finished writing are
    left out; ``images_only`` keeps them and reads no masks (for making masks anew)."""
    root = Path(root)
    if not root.is_dir():
        raise CaptureError(f"{root}: capture directory not found")
    refuse_loops_in(root)
    pending = () if images_only else pending_frames(root)
    try:
        image_paths = _frame_files(root / "images", required=True, leave_out=frozenset(pending))
        sizes = {cam: image_size(next(iter(files.values()))) for cam, files in image_paths.items()}
        cameras, source = load_calibration(root, sizes)
        names = [cam.name for cam in cameras]
        _match_folders(root / "images", names, image_paths)
    except CaptureError as exc:
        if not pending:
            raise
        raise CaptureError(
            f"{exc}; {len(pending)} frame(s) left out, which `mvcap ingest` has not finished: "
            "run it again"
        ) from None
    frames = _common_frames(root / "images", image_paths)
    mask_paths = None
    if (root / "masks").is_dir() and not images_only:
        mask_paths = _frame_files(root / "masks", required=False, leave_out=frozenset(pending))
        _match_folders(root / "masks", names, mask_paths)
        _require_frames(root / "masks", mask_paths, frames)
    for cam in cameras:
        for frame in (frames[0], frames[-1]):
            _check_header(image_paths[cam.name][frame], cam)
    path = root / "skeleton.json"
    skeleton = None
    if with_skeleton and path.exists():  # a link out of the capture is refused, as in `run`
        skeleton = read_skeleton(inside(root, path.name, CaptureError, str(path)))
    fps = read_fps(root)
    return Capture(
        root,
        tuple(cameras),
        tuple(frames),
        source,
        skeleton,
        image_paths,
        mask_paths,
        fps,
        tuple(sorted(pending, key=int)),
    )


def pending_frames(root: Path) -> tuple[str, ...]:
    """Frames whose files `mvcap ingest` is writing, or was writing when it was killed."""
    folder = Path(root) / INGEST_RECORDS
    names = [p.name[: -len(PENDING)] for p in folder.glob(f"*{PENDING}")] if folder.is_dir() else []
    return tuple(name for name in names if _FRAME_RE.match(name))


def load_calibration(
    root: Path, sizes: dict[str, tuple[int, int]] | None = None
) -> tuple[list[Camera], str]:
    """The capture's cameras and where they came from (``"colmap"`` or ``"easymocap"``).

    Args:
        sizes: ``{camera: (width, height)}`` for EasyMocap files that store no image size.
    """
    root = Path(root)
    try:
        if (root / "calibration").is_dir():
            return read_colmap(root / "calibration"), "colmap"
        intri, extri = root / "intri.yml", root / "extri.yml"
        if intri.exists() or extri.exists():
            return read_easymocap(intri, extri, sizes), "easymocap"
    except CalibrationError as exc:
        raise CaptureError(str(exc)) from None
    raise CaptureError(
        f"{root}: no calibration: expected calibration/ (a COLMAP model) or intri.yml + extri.yml"
    )


def _frame_files(
    folder: Path, required: bool, leave_out: frozenset = frozenset()
) -> dict[str, dict[str, Path]]:
    if not folder.is_dir():
        raise CaptureError(
            f"{folder}: folder not found (expected {folder.name}/<camera>/<frame>.png)"
        )
    refuse_loops_in(folder)
    table = {}
    for cam_dir in sorted(p for p in folder.iterdir() if p.is_dir()):
        files = {}
        for path in sorted(cam_dir.iterdir()):
            if path.stem in leave_out:
                continue
            if path.suffix.lower() in IMAGE_SUFFIXES and _FRAME_RE.match(path.stem):
                if path.stem in files:
                    raise CaptureError(f"{path}: frame {path.stem} exists in two formats")
                files[path.stem] = path
        if files or required:
            table[cam_dir.name] = files
    if not table:
        raise CaptureError(f"{folder}: no camera folders")
    for cam, files in table.items():
        if not files:
            raise CaptureError(f"{folder / cam}: no frames (<frame>.png with a numeric name)")
    return table


def _match_folders(folder: Path, names: list[str], table: dict) -> None:
    missing = [n for n in names if n not in table]
    extra = [n for n in table if n not in names]
    if missing or extra:
        parts = []
        if missing:
            parts.append(f"calibrated cameras without a folder: {_listing(missing)}")
        if extra:
            parts.append(f"folders without calibration: {_listing(extra)}")
        raise CaptureError(f"{folder}: cameras do not match the calibration ({'; '.join(parts)})")


def _common_frames(folder: Path, table: dict) -> list[str]:
    frames = sorted(set().union(*(files.keys() for files in table.values())), key=int)
    _require_frames(folder, table, frames)
    return frames


def _require_frames(folder: Path, table: dict, frames: list[str]) -> None:
    for cam, files in table.items():
        lacking = [f for f in frames if f not in files]
        if lacking:
            raise CaptureError(
                f"{folder / cam}: camera {cam!r} lacks {len(lacking)} frame(s) that others have: "
                f"{_listing(lacking)}"
            )


def _check_header(path: Path, cam: Camera) -> None:
    try:
        size = image_size(path)
    except CalibrationError as exc:
        raise CaptureError(str(exc)) from None
    if size != (cam.width, cam.height):
        raise CaptureError(
            f"{path}: image is {size[0]}x{size[1]} but camera {cam.name!r} is calibrated for "
            f"{cam.width}x{cam.height}"
        )


def _listing(items: list[str]) -> str:
    shown = ", ".join(items[:_MAX_LISTED])
    return shown + (f", ... ({len(items)} in all)" if len(items) > _MAX_LISTED else "")
