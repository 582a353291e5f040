"""Reconstruction of one frame of a capture, and the files it leaves in ``OUT/meshes``.

Per frame: visual hull from the masks, photo-consistency refinement (volumetric graph cut), then
per-vertex visibility and ZNCC on the final mesh. Outputs, each written atomically, the PLY last
so that its presence marks a complete frame:

    OUT/meshes/<frame>.vis.npz   cameras (C,) str, visibility (N, C) bool
    OUT/meshes/<frame>.json      per-stage seconds, counts, voxel size, cameras left out
    OUT/meshes/<frame>.ply       vertices, faces, normals, zncc (float), n_views (int)
    OUT/recon.json               the options, every frame's status, why frames were skipped

A camera whose mask is empty at a frame is left out of that frame (its segmentation failed or
it does not see the subject; either way it says nothing about the shape): the frame is
reconstructed from the others, and skipped (:class:`FrameSkipped`) when fewer than
``ReconOptions.min_cameras`` remain.
"""

from __future__ import annotations

import io
import json
import os
import time
import zipfile
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from data_tools.capture import Capture
from data_tools.config import to_dict
from data_tools.errors import CaptureError
from data_tools.jsonio import read_json, write_json
from recon.errors import ReconError
from recon.graphcut import RefineOptions, refine
from recon.mesh import Mesh
from recon.mesh_io import MeshFormatError, read_ply, write_ply
from recon.photo_consistency import ZnccOptions, mesh_photo_consistency
from recon.visibility import VisibilityOptions
from recon.visual_hull import HullOptions, visual_hull

RUN_RECORD = "recon.json"


@dataclass(frozen=True)
class ReconOptions:
    """Options of :func:`reconstruct_frame`; each stage's own options object, documented there.

    Attributes:
        refine: run the photo-consistency refinement after the hull (default True).
        min_cameras: cameras with foreground in their mask that a frame needs, else it is
            skipped; default 2, the fewest that bound the subject in depth (one silhouette is
            an unbounded cone) and that can give a vertex a ZNCC (a pair of views).
    """

    hull: HullOptions = field(default_factory=HullOptions)
    refine: bool = True
    min_cameras: int = 2
    refinement: RefineOptions = field(default_factory=RefineOptions)
    visibility: VisibilityOptions = field(default_factory=VisibilityOptions)
    zncc: ZnccOptions = field(default_factory=ZnccOptions)

    def __post_init__(self):
        if self.min_cameras < 2:
            raise ReconError(f"min_cameras must be at least 2, got {self.min_cameras}")


class FrameSkipped(ReconError):
    """A frame with too few usable cameras to reconstruct; the message says which and why."""


@dataclass(frozen=True)
class FrameResult:
    """One reconstructed frame.

    Attributes:
        visibility: ``(N, C) bool`` over all the capture's cameras (False for those left out).
        left_out: the cameras whose mask was empty at this frame.
    """

    frame: str
    mesh: Mesh
    visibility: np.ndarray
    voxel: float
    seconds: dict
    left_out: tuple[str, ...] = ()


def reconstruct_frame(capture: Capture, frame: str, options: ReconOptions) -> FrameResult:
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
    mesh = hull.mesh
    if options.refine:
        with _timed(seconds, "refine"):
            mesh = refine(hull, cameras, images, options.refinement).mesh
    with _timed(seconds, "photo_consistency"):
        result = mesh_photo_consistency(mesh, cameras, images, options.visibility, options.zncc)
    mesh.attributes["zncc"] = result.zncc.astype(np.float32)
    mesh.attributes["n_views"] = result.n_views.astype(np.int32)
    visibility = np.zeros((mesh.n_vertices, len(all_masks)), dtype=bool)
    visibility[:, used] = result.visibility
    return FrameResult(frame, mesh, visibility, hull.volume.grid.voxel, seconds, left_out)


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
            "cameras_left_out": list(result.left_out),
            "seconds": {k: round(v, 3) for k, v in result.seconds.items()},
        },
    )
    write_ply(folder / f"{result.frame}.ply", result.mesh)


def options_record(options: ReconOptions) -> dict:
    """``options`` as plain JSON values, as :data:`RUN_RECORD` stores them."""
    return json.loads(json.dumps(to_dict(options)))


def earlier_frames(out: Path, options: ReconOptions, force: bool) -> list[dict]:
    """The frame entries of ``out/recon.json`` to keep beside this run's.

    Refuses (``CaptureError``) an ``out`` reconstructed with other options unless ``force``,
    which starts the record afresh; frames with complete outputs are kept only when the options
    are the same.
    """
    path = Path(out) / RUN_RECORD
    if not path.is_file():
        return []
    record = read_json(path)
    if not isinstance(record, dict) or not isinstance(record.get("frames"), list):
        raise CaptureError(f"{path}: not a reconstruction record (delete it, or use --force)")
    difference = _first_difference(record.get("options"), options_record(options))
    if difference is None:
        return [entry for entry in record["frames"] if isinstance(entry, dict)]
    if force:
        return []
    raise CaptureError(
        f"{out}: holds a reconstruction made with other options ({difference}): use --force "
        "to redo its frames, or another output directory"
    )


def write_run_record(out: Path, options: ReconOptions, outcomes, earlier: list[dict]) -> dict:
    """Write ``out/recon.json``: the options, each frame's status and why frames were skipped.

    Args:
        outcomes: this run's frames, objects with ``frame``, ``status`` (``done``, ``kept`` or
            ``skipped``), ``reason`` and ``vertices``
            (:class:`data_tools.frames_runner.FrameOutcome`).
        earlier: entries of frames outside this run, from :func:`earlier_frames`.
    """
    entries = {entry.get("frame"): entry for entry in earlier}
    for o in outcomes:
        entries[o.frame] = {
            "frame": o.frame,
            "status": o.status,
            "reason": o.reason,
            "vertices": o.vertices,
        }
    frames = sorted(entries.values(), key=lambda entry: int(entry["frame"]))
    record = {
        "options": options_record(options),
        "frames": frames,
        "skipped": {e["frame"]: e["reason"] for e in frames if e["status"] == "skipped"},
    }
    write_json(Path(out) / RUN_RECORD, record)
    return record


def _first_difference(old, new, key: str = "") -> str | None:
    """``"hull.voxel: 'auto' before, 0.2 now"`` for the first key where ``old`` and ``new``
    differ, ``None`` when they are equal."""
    if isinstance(old, dict) and isinstance(new, dict):
        for name in dict.fromkeys([*old, *new]):
            found = _first_difference(old.get(name), new.get(name), f"{key}.{name}".lstrip("."))
            if found:
                return found
        return None
    return None if old == new else f"{key or 'options'}: {old!r} before, {new!r} now"


def frame_complete(out: Path, frame: str) -> bool:
    """Whether ``out/meshes`` holds a complete, readable result for ``frame``."""
    folder = Path(out) / "meshes"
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


class PickledData(CaptureError):
    """A file that holds pickled Python objects, which mvcap never writes and never loads."""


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


def _write_bytes(path: Path, data: bytes) -> None:
    tmp = path.with_name(f".{path.name}.tmp{os.getpid()}")
    tmp.write_bytes(data)
    os.replace(tmp, path)


@contextmanager
def _timed(record: dict, key: str):
    start = time.perf_counter()
    yield
    record[key] = time.perf_counter() - start
