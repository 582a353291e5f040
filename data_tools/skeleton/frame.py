"""One frame of a capture as the skeleton fit sees it: cameras, images, masks, visual hull."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from data_tools.capture.load import Capture
from data_tools.errors import CaptureError
from recon.camera import Camera
from recon.errors import ReconError
from recon.mesh import Mesh
from recon.visual_hull import HullOptions, visual_hull


@dataclass(frozen=True, eq=False)
class FrameViews:
    """Attributes: ``frame`` id; ``cameras``, ``images`` (``(H, W, 3) uint8`` RGB) and
    ``masks`` (``(H, W) bool``, or ``None`` when the capture has none), one per camera."""

    frame: str
    cameras: list[Camera]
    images: list[np.ndarray]
    masks: list[np.ndarray] | None


def frame_views(capture: Capture, frame: str | None = None) -> FrameViews:
    """The views of ``frame`` (default: the capture's first frame)."""
    frame = capture.frames[0] if frame is None else frame
    if frame not in capture.frames:
        raise CaptureError(
            f"--frame {frame!r}: not a frame of {capture.root} "
            f"({capture.frames[0]}..{capture.frames[-1]})"
        )
    cameras = list(capture.cameras)
    images = [capture.image(cam.name, frame) for cam in cameras]
    masks = [capture.mask(cam.name, frame) for cam in cameras] if capture.has_masks else None
    return FrameViews(frame, cameras, images, masks)


def frame_hull(views: FrameViews, options: HullOptions | None = None) -> Mesh:
    """The frame's visual hull (metres, outward vertex normals); the masks are required."""
    if views.masks is None:
        raise CaptureError("the skeleton fit needs masks/ (run `mvcap ingest` first)")
    try:
        mesh = visual_hull(views.cameras, views.masks, options or HullOptions()).mesh
    except ReconError as exc:
        raise CaptureError(f"frame {views.frame}: visual hull: {exc}") from None
    return mesh if mesh.normals is not None else mesh.with_vertex_normals()
