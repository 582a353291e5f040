"""The files one reconstructed frame leaves in ``OUT/meshes``, each written atomically:

    <frame>.vis.npz   cameras (C,) str, visibility (N, C) bool
    <frame>.ply       vertices, faces, normals, zncc (float), n_views (int)
    <frame>.json      per-stage seconds, counts, voxel size, cameras left out, the process
                      that made it (host, pid, resident memory now and at its peak), and its
                      provenance: the digests of its inputs and calibration
                      (:mod:`.provenance`) and of the two files above

The record is written last: a frame is complete, and may be kept, only when its record names
the current inputs and the bytes of the PLY and the visibility it describes.
"""

from __future__ import annotations

import io
import zipfile
from pathlib import Path

import numpy as np

from checks.files import opened
from data_tools.errors import CaptureError
from data_tools.files.atomic import write_bytes
from data_tools.files.digest import folder_digests
from data_tools.files.jsonio import write_json
from data_tools.files.schema import FrameRecord, read_validated
from data_tools.parallel.runner import process_memory
from data_tools.reconstruction.frame import ReconstructedFrame
from recon.mesh_io import MeshFormatError, read_ply, write_ply

MESHES = "meshes"


class PickledData(CaptureError):
    """A file that holds pickled Python objects, which mvcap never writes and never loads."""


def write_frame(
    out: Path, result: ReconstructedFrame, camera_names: list[str], inputs: str, calibration: str
) -> None:
    """Write the frame's files under ``out/meshes``, the record with the digests of its
    ``inputs``, ``calibration`` and files last."""
    folder = Path(out) / MESHES
    folder.mkdir(parents=True, exist_ok=True)
    buffer = io.BytesIO()
    np.savez_compressed(buffer, cameras=np.array(camera_names), visibility=result.visibility)
    write_bytes(folder / f"{result.frame}.vis.npz", buffer.getvalue())
    write_ply(folder / f"{result.frame}.ply", result.mesh)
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
            "why_left_out": list(result.why),
            "seconds": {k: round(v, 3) for k, v in result.seconds.items()},
            "process": process_memory(),
            "inputs": inputs,
            "calibration": calibration,
            "outputs": folder_digests(folder, _outputs(result.frame)),
        },
    )


def frame_complete(out: Path, frame: str, inputs: str) -> bool:
    """Whether ``out/meshes`` holds a complete, readable result for ``frame`` made from
    ``inputs`` (:func:`.provenance.frame_inputs`): its record names them and the bytes of its
    PLY and visibility."""
    folder = Path(out) / MESHES
    paths = [folder / f"{frame}{suffix}" for suffix in (".ply", ".vis.npz", ".json")]
    if not all(p.is_file() for p in paths):
        return False
    try:
        _, visibility = read_visibility(paths[1])
        record = read_validated(FrameRecord, paths[2], "a frame record")
        if record.inputs != inputs or record.outputs != folder_digests(folder, _outputs(frame)):
            return False
        mesh = read_ply(paths[0])
    except PickledData:
        raise
    except (MeshFormatError, CaptureError):
        return False
    return "zncc" in mesh.attributes and len(visibility) == mesh.n_vertices


def frame_record(meshes: Path, frame: str) -> FrameRecord | None:
    """The frame's ``<frame>.json`` record, checked (``None`` without one)."""
    path = Path(meshes) / f"{frame}.json"
    return read_validated(FrameRecord, path, "a frame record") if path.is_file() else None


def _outputs(frame: str) -> tuple[str, str]:
    return f"{frame}.ply", f"{frame}.vis.npz"


def read_visibility(path: Path) -> tuple[np.ndarray, np.ndarray]:
    """``cameras (C,) str`` and ``visibility (N, C) bool`` of a ``<frame>.vis.npz``.

    Never unpickles: a file holding Python objects raises :class:`PickledData`.
    """
    try:
        with opened(path, "arrays", CaptureError) as fh, np.load(fh, allow_pickle=False) as vis:
            cameras, visibility = vis["cameras"], vis["visibility"]
    except CaptureError:
        raise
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
        records[frame] = read_validated(FrameRecord, path, "a frame record").model_dump()
    return records
