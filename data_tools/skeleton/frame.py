"""One frame of a capture as the skeleton fit sees it: cameras, images, masks, visual hull."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from data_tools.capture.load import Capture
from data_tools.capture.masks import grouped, mask_problem
from data_tools.errors import CaptureError
from recon.camera import Camera
from recon.errors import ReconError
from recon.mesh import Mesh
from recon.visual_hull import HullOptions, visual_hull


@dataclass(frozen=True, eq=False)
class FrameViews:
    """Attributes: ``frame`` id; ``cameras``, ``images`` (``(H, W, 3) uint8`` RGB) and
    ``masks`` (``(H, W) bool``, or ``None`` when the capture has none), one per camera;
    ``problems``: why each camera's mask gives no silhouette (``""``: it does; empty without
    masks); ``left_out``: the cameras :func:`fit_views` left out for that, by reason."""

    frame: str
    cameras: list[Camera]
    images: list[np.ndarray]
    masks: list[np.ndarray] | None
    problems: list[str] = field(default_factory=list)
    left_out: tuple[str, ...] = ()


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
    if not capture.has_masks:
        return FrameViews(frame, cameras, images, None)
    levels = [capture.mask_levels(cam.name, frame) for cam in cameras]
    masks = [level > 127 for level in levels]
    return FrameViews(frame, cameras, images, masks, [mask_problem(level) for level in levels])


def fit_views(views: FrameViews, exclude: tuple[str, ...]) -> FrameViews:
    """The views the fit uses: without the cameras in ``exclude``, nor those whose mask gives
    no silhouette (empty, or all foreground: as `mvcap recon` leaves them out); at least two."""
    names = [cam.name for cam in views.cameras]
    unknown = [name for name in exclude if name not in names]
    if unknown:
        raise CaptureError(f"--exclude {','.join(unknown)}: no such camera ({', '.join(names)})")
    problems = views.problems or [""] * len(names)
    unusable = [(n, why) for n, why in zip(names, problems) if why and n not in exclude]
    keep = [i for i, name in enumerate(names) if name not in exclude and not problems[i]]
    if len(keep) < 2 and not unusable:
        raise CaptureError(f"--exclude leaves {len(keep)} camera: the fit needs two")
    if len(keep) < 2:
        raise CaptureError(
            f"frame {views.frame}: {len(keep)} of {len(keep) + len(unusable)} cameras have a "
            f"silhouette in their mask, the fit needs two ({'; '.join(grouped(unusable))})"
        )
    return FrameViews(
        views.frame,
        [views.cameras[i] for i in keep],
        [views.images[i] for i in keep],
        None if views.masks is None else [views.masks[i] for i in keep],
        [problems[i] for i in keep],
        grouped(unusable),
    )


def frame_hull(views: FrameViews, options: HullOptions | None = None) -> Mesh:
    """The frame's visual hull (metres, outward vertex normals); the masks are required."""
    if views.masks is None:
        raise CaptureError("the skeleton fit needs masks/ (run `mvcap ingest` first)")
    try:
        mesh = visual_hull(views.cameras, views.masks, options or HullOptions()).mesh
    except ReconError as exc:
        raise CaptureError(f"frame {views.frame}: visual hull: {exc}") from None
    return mesh if mesh.normals is not None else mesh.with_vertex_normals()
