"""Reconstruction of one frame of a capture, and the files it leaves in ``OUT/meshes``.

Per frame: visual hull from the masks, photo-consistency refinement (volumetric graph cut), then
per-vertex visibility and ZNCC on the final mesh. Outputs, each written atomically, the PLY last
so that its presence marks a complete frame:

    OUT/meshes/<frame>.vis.npz   cameras (C,) str, visibility (N, C) bool
    OUT/meshes/<frame>.json      per-stage seconds, counts, voxel size
    OUT/meshes/<frame>.ply       vertices, faces, normals, zncc (float), n_views (int)
"""

from __future__ import annotations

import io
import os
import time
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from data_tools.capture import Capture
from data_tools.errors import CaptureError
from data_tools.jsonio import read_json, write_json
from recon.graphcut import RefineOptions, refine
from recon.mesh import Mesh
from recon.mesh_io import MeshFormatError, read_ply, write_ply
from recon.photo_consistency import ZnccOptions, mesh_photo_consistency
from recon.visibility import VisibilityOptions
from recon.visual_hull import HullOptions, visual_hull


@dataclass(frozen=True)
class ReconOptions:
    """Options of :func:`reconstruct_frame`; each stage's own options object, documented there.

    Attributes:
        refine: run the photo-consistency refinement after the hull (default True).
    """

    hull: HullOptions = field(default_factory=HullOptions)
    refine: bool = True
    refinement: RefineOptions = field(default_factory=RefineOptions)
    visibility: VisibilityOptions = field(default_factory=VisibilityOptions)
    zncc: ZnccOptions = field(default_factory=ZnccOptions)


@dataclass(frozen=True)
class FrameResult:
    frame: str
    mesh: Mesh
    visibility: np.ndarray
    voxel: float
    seconds: dict


def reconstruct_frame(capture: Capture, frame: str, options: ReconOptions) -> FrameResult:
    """Mesh (with ``zncc`` and ``n_views`` vertex attributes) and visibility of one frame."""
    seconds = {}
    with _timed(seconds, "load"):
        cameras = list(capture.cameras)
        masks = [capture.mask(cam.name, frame) for cam in cameras]
        images = [capture.image(cam.name, frame) for cam in cameras]
    with _timed(seconds, "hull"):
        hull = visual_hull(cameras, masks, options.hull)
    mesh = hull.mesh
    if options.refine:
        with _timed(seconds, "refine"):
            mesh = refine(hull, cameras, images, options.refinement).mesh
    with _timed(seconds, "photo_consistency"):
        result = mesh_photo_consistency(mesh, cameras, images, options.visibility, options.zncc)
    mesh.attributes["zncc"] = result.zncc.astype(np.float32)
    mesh.attributes["n_views"] = result.n_views.astype(np.int32)
    return FrameResult(frame, mesh, result.visibility, hull.volume.grid.voxel, seconds)


def write_frame(out: Path, result: FrameResult, camera_names: list[str]) -> None:
    """Write the frame's files under ``out/meshes`` (the PLY last)."""
    folder = Path(out) / "meshes"
    folder.mkdir(parents=True, exist_ok=True)
    buffer = io.BytesIO()
    np.savez_compressed(buffer, cameras=np.array(camera_names), visibility=result.visibility)
    _write_bytes(folder / f"{result.frame}.vis.npz", buffer.getvalue())
    zncc = result.mesh.attributes["zncc"]
    write_json(
        folder / f"{result.frame}.json",
        {
            "frame": result.frame,
            "vertices": result.mesh.n_vertices,
            "faces": len(result.mesh.faces),
            "voxel": result.voxel,
            "mean_zncc": float(zncc[zncc > -1].mean()) if (zncc > -1).any() else None,
            "seconds": {k: round(v, 3) for k, v in result.seconds.items()},
        },
    )
    write_ply(folder / f"{result.frame}.ply", result.mesh)


def frame_complete(out: Path, frame: str) -> bool:
    """Whether ``out/meshes`` holds a complete, readable result for ``frame``."""
    folder = Path(out) / "meshes"
    paths = [folder / f"{frame}{suffix}" for suffix in (".ply", ".vis.npz", ".json")]
    if not all(p.is_file() for p in paths):
        return False
    try:
        mesh = read_ply(paths[0])
        with np.load(paths[1], allow_pickle=False) as vis:
            rows = vis["visibility"].shape[0]
        read_json(paths[2])
    except (MeshFormatError, CaptureError, OSError, ValueError, KeyError):
        return False
    return "zncc" in mesh.attributes and rows == mesh.n_vertices


def _write_bytes(path: Path, data: bytes) -> None:
    tmp = path.with_name(f".{path.name}.tmp{os.getpid()}")
    tmp.write_bytes(data)
    os.replace(tmp, path)


@contextmanager
def _timed(record: dict, key: str):
    start = time.perf_counter()
    yield
    record[key] = time.perf_counter() - start
