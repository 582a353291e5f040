"""Reconstruction of one frame of a capture: visual hull from the masks, photo-consistency
refinement (volumetric graph cut), then per-vertex visibility and ZNCC on the final mesh.

A camera whose mask is empty at a frame is left out of that frame (its segmentation failed or
it does not see the subject; either way it says nothing about the shape), and so is one whose
mask is (almost) all foreground, which carves nothing and would make the hull the whole volume
the cameras surround: the frame is reconstructed from the others, and skipped
(:class:`FrameSkipped`) when fewer than ``ReconOptions.min_cameras`` remain. Why each camera
was left out is kept, naming the likely cause of an empty mask stored as 0/1.
"""

from __future__ import annotations

import time
from contextlib import contextmanager
from dataclasses import dataclass

import numpy as np

from data_tools.capture.load import Capture
from data_tools.capture.masks import grouped, mask_problem
from data_tools.reconstruction.memory import voxel_budget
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
        left_out: the cameras left out at this frame; ``why``: the reason for each.
    """

    frame: str
    mesh: Mesh
    visibility: np.ndarray
    voxel: float
    seconds: dict
    left_out: tuple[str, ...] = ()
    why: tuple[str, ...] = ()


def reconstruct_frame(capture: Capture, frame: str, options: ReconOptions) -> ReconstructedFrame:
    """Mesh (with ``zncc`` and ``n_views`` vertex attributes) and visibility of one frame.

    Raises :class:`FrameSkipped` when fewer than ``options.min_cameras`` masks have foreground.
    """
    seconds = {}
    with _timed(seconds, "load"):
        levels = [capture.mask_levels(cam.name, frame) for cam in capture.cameras]
        why = [mask_problem(mask) for mask in levels]
        used = [i for i, reason in enumerate(why) if not reason]
        left_out = tuple(cam.name for cam, reason in zip(capture.cameras, why) if reason)
        reasons = grouped([(cam.name, r) for cam, r in zip(capture.cameras, why) if r])
        if len(used) < options.min_cameras:
            raise FrameSkipped(
                f"{len(used)} of {len(levels)} cameras have a silhouette in their mask at this "
                f"frame, {options.min_cameras} needed ({'; '.join(reasons)})"
            )
        cameras = [capture.cameras[i] for i in used]
        masks = [levels[i] > 127 for i in used]
        images = [capture.image(cam.name, frame) for cam in cameras]
    with _timed(seconds, "hull"):
        hull = visual_hull(cameras, masks, options.hull, voxel_budget(options.refine))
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
    visibility = np.zeros((mesh.n_vertices, len(levels)), dtype=bool)
    visibility[:, used] = result.visibility
    voxel = hull.volume.grid.voxel
    return ReconstructedFrame(frame, mesh, visibility, voxel, seconds, left_out, reasons)


@contextmanager
def _timed(record: dict, key: str):
    start = time.perf_counter()
    yield
    record[key] = time.perf_counter() - start
