"""Reconstruction of one frame of a capture: visual hull from the masks, photo-consistency
refinement (volumetric graph cut), then per-vertex visibility and ZNCC on the final mesh.

A camera whose mask is empty at a frame is left out of that frame (its segmentation failed or
it does not see the subject; either way it says nothing about the shape): the frame is
reconstructed from the others, and skipped (:class:`FrameSkipped`) when fewer than
``ReconOptions.min_cameras`` remain.
"""

from __future__ import annotations

import time
from contextlib import contextmanager
from dataclasses import dataclass

import numpy as np

from data_tools.capture.load import Capture
from data_tools.reconstruction.options import ReconOptions
from recon.errors import ReconError
from recon.graphcut import refine
from recon.mesh import Mesh
from recon.photo_consistency import mesh_photo_consistency, prepare_views
from recon.visual_hull import visual_hull


class FrameSkipped(ReconError):
    """A frame with too few usable cameras to reconstruct; the message says which and why."""


@dataclass(frozen=True)
class ReconstructedFrame:
    """One reconstructed frame.

    Attributes:
        mesh: vertices, faces, normals and the ``zncc`` (float32) and ``n_views`` (int32)
            vertex attributes.
        visibility: ``(N, C) bool`` over all the capture's cameras (False for those left out).
        voxel: the voxel size the hull was carved at, metres.
        seconds: wall time per stage (load, hull, refine, photo_consistency).
        left_out: the cameras whose mask was empty at this frame.
    """

    frame: str
    mesh: Mesh
    visibility: np.ndarray
    voxel: float
    seconds: dict
    left_out: tuple[str, ...] = ()


def reconstruct_frame(capture: Capture, frame: str, options: ReconOptions) -> ReconstructedFrame:
    """Mesh (with ``zncc`` and ``n_views`` vertex attributes) and visibility of one frame.

    Raises :class:`FrameSkipped` when fewer than ``options.min_cameras`` masks have foreground.
    """
    seconds = {}
    with _timed(seconds, "load"):
        all_masks = [capture.mask(cam.name, frame) for cam in capture.cameras]
        used = [i for i, mask in enumerate(all_masks) if mask.any()]
        left_out = tuple(
            cam.name for cam, mask in zip(capture.cameras, all_masks) if not mask.any()
        )
        if len(used) < options.min_cameras:
            raise FrameSkipped(
                f"{len(used)} of {len(all_masks)} cameras have foreground in their mask at this "
                f"frame, {options.min_cameras} needed (empty: {', '.join(left_out)})"
            )
        cameras = [capture.cameras[i] for i in used]
        masks = [all_masks[i] for i in used]
        images = [capture.image(cam.name, frame) for cam in cameras]
    with _timed(seconds, "hull"):
        hull = visual_hull(cameras, masks, options.hull)
    mesh, views = hull.mesh, None
    if options.refine:
        with _timed(seconds, "refine"):
            # Prepared once for both ZNCC stages, unless their options prepare them differently.
            views = prepare_views(cameras, images, options.zncc)
            shared = options.refinement.cost.zncc.view_key == options.zncc.view_key
            mesh = refine(hull, cameras, images, options.refinement, views if shared else None).mesh
    with _timed(seconds, "photo_consistency"):
        result = mesh_photo_consistency(
            mesh, cameras, images, options.visibility, options.zncc, views
        )
    mesh.attributes["zncc"] = result.zncc.astype(np.float32)
    mesh.attributes["n_views"] = result.n_views.astype(np.int32)
    visibility = np.zeros((mesh.n_vertices, len(all_masks)), dtype=bool)
    visibility[:, used] = result.visibility
    return ReconstructedFrame(frame, mesh, visibility, hull.volume.grid.voxel, seconds, left_out)


@contextmanager
def _timed(record: dict, key: str):
    start = time.perf_counter()
    yield
    record[key] = time.perf_counter() - start
