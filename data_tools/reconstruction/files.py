"""The files one reconstructed frame leaves in ``OUT/meshes``, each written atomically, the PLY
last so that its presence marks a complete frame:

    <frame>.vis.npz   cameras (C,) str, visibility (N, C) bool
    <frame>.json      per-stage seconds, counts, voxel size, cameras left out, and the process
                      that made it (host, pid, resident memory now and at its peak)
    <frame>.ply       vertices, faces, normals, zncc (float), n_views (int)
"""

from __future__ import annotations

import io
import zipfile
from pathlib import Path

import numpy as np

from data_tools.errors import CaptureError
from data_tools.files.atomic import write_bytes
from data_tools.files.jsonio import read_json, write_json
from data_tools.parallel.runner import process_memory
from data_tools.reconstruction.frame import ReconstructedFrame
from recon.mesh_io import MeshFormatError, read_ply, write_ply

MESHES = "meshes"


class PickledData(CaptureError):
    """A file that holds pickled Python objects, which mvcap never writes and never loads."""


def write_frame(out: Path, result: ReconstructedFrame, camera_names: list[str]) -> None:
    """Write the frame's files under ``out/meshes`` (the PLY last)."""
    folder = Path(out) / MESHES
    folder.mkdir(parents=True, exist_ok=True)
    buffer = io.BytesIO()
    np.savez_compressed(buffer, cameras=np.array(camera_names), visibility=result.visibility)
    write_bytes(folder / f"{result.frame}.vis.npz", buffer.getvalue())
    zncc = result.mesh.attributes["zncc"]
    write_json(
        folder / f"{result.frame}.json",
        {
            "frame": result.frame,
            "vertices": result.mesh.n_vertices,
            "faces": len(result.mesh.faces),
            "voxel": result.voxel,
            "mean_zncc": float(zncc[zncc > -1].mean()) if (zncc > -1).any() else None,
            "cameras_left_out": list(result.left_out),
            "seconds": {k: round(v, 3) for k, v in result.seconds.items()},
            "process": process_memory(),
        },
    )
    write_ply(folder / f"{result.frame}.ply", result.mesh)


def frame_complete(out: Path, frame: str) -> bool:
    """Whether ``out/meshes`` holds a complete, readable result for ``frame``."""
    folder = Path(out) / MESHES
    paths = [folder / f"{frame}{suffix}" for suffix in (".ply", ".vis.npz", ".json")]
    if not all(p.is_file() for p in paths):
        return False
    try:
        mesh = read_ply(paths[0])
        _, visibility = read_visibility(paths[1])
        read_json(paths[2])
    except PickledData:
        raise
    except (MeshFormatError, CaptureError):
        return False
    return "zncc" in mesh.attributes and len(visibility) == mesh.n_vertices


def read_visibility(path: Path) -> tuple[np.ndarray, np.ndarray]:
    """``cameras (C,) str`` and ``visibility (N, C) bool`` of a ``<frame>.vis.npz``.

    Never unpickles: a file holding Python objects raises :class:`PickledData`.
    """
    try:
        with np.load(path, allow_pickle=False) as vis:
            cameras, visibility = vis["cameras"], vis["visibility"]
    except ValueError as exc:
        if "pickle" in str(exc):
            raise PickledData(
                f"{path}: holds pickled Python objects, which mvcap never writes nor loads "
                "(delete the file to reconstruct the frame again)"
            ) from None
        raise CaptureError(f"{path}: not a visibility file ({exc})") from None
    except (OSError, KeyError, EOFError, zipfile.BadZipFile) as exc:
        raise CaptureError(f"{path}: not a visibility file ({exc})") from None
    if (
        visibility.dtype != bool
        or visibility.ndim != 2
        or cameras.shape != (visibility.shape[1],)
        or cameras.dtype.kind != "U"
    ):
        raise CaptureError(f"{path}: expected cameras (C,) str and visibility (N, C) bool")
    return cameras, visibility


def mesh_frames(meshes: Path) -> list[str]:
    """Frame ids of the ``<frame>.ply`` files in ``meshes``, in time order."""
    stems = [p.name[: -len(".ply")] for p in Path(meshes).glob("*.ply")]
    return sorted((s for s in stems if s.isdigit()), key=int)


def read_frame_records(meshes: Path, frames: list[str]) -> dict[str, dict]:
    """Frame id to its ``<frame>.json`` record (``seconds`` per stage, ``voxel`` in metres,
    counts), for the frames that have one."""
    records = {}
    for frame in frames:
        path = Path(meshes) / f"{frame}.json"
        if not path.is_file():
            continue
        record = read_json(path)
        if not (isinstance(record, dict) and isinstance(record.get("seconds"), dict)):
            raise CaptureError(f"{path}: expected an object with 'seconds' per stage")
        records[frame] = record
    return records
