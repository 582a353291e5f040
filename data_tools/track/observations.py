"""What the tracker reads from meshes: the model from the first frame's, an observation from
each later one (without the parts away from the subject), and which frames a folder of meshes
covers."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from data_tools.capture.load import Capture
from data_tools.errors import CaptureError
from recon.errors import ReconError
from recon.mesh import Mesh
from recon.mesh_io import read_ply
from tracking.capsules import segment_distances
from tracking.errors import TrackingError
from tracking.model import SkinBoneModel, build_model
from tracking.neighbours import KnnIndex
from tracking.observation import Observation
from tracking.pose import Pose, PoseSpace
from tracking.skeleton import Skeleton
from tracking.template import TemplateOptions, away_from_body
from tracking.tracker import METHODS, TrackOptions


def required_skeleton(capture: Capture) -> Skeleton:
    """The capture's skeleton at its first frame, which the tracker cannot do without."""
    if capture.skeleton is None:
        raise CaptureError(
            f"{capture.root / 'skeleton.json'}: file not found (the tracker needs the skeleton "
            "at the first frame)"
        )
    return capture.skeleton


def tracked_frames(folder: Path, capture_frames) -> list[str]:
    """The capture's frames from the first to the last that has a mesh in ``folder``.

    The first frame must have one; frames between without a usable mesh are tracked as
    "missing" (the previous pose carried forward).
    """
    if not folder.is_dir():
        raise CaptureError(
            f"{folder}: no meshes folder (run `mvcap recon CAPTURE OUT` first, or give --meshes)"
        )
    present = [i for i, f in enumerate(capture_frames) if (folder / f"{f}.ply").is_file()]
    if not present or present[0] != 0:
        raise CaptureError(
            f"{folder / (capture_frames[0] + '.ply')}: missing; the model is built from the "
            "capture's first frame, the frame skeleton.json describes"
        )
    return list(capture_frames[: present[-1] + 1])


def read_mesh(path: Path) -> Mesh:
    """A mesh with vertex normals (computed from its faces when the file has none)."""
    mesh = read_ply(path)
    if mesh.n_vertices == 0:
        raise CaptureError(f"{path}: the mesh is empty")
    return mesh if mesh.normals is not None else mesh.with_vertex_normals()


def model_from_mesh(
    skeleton: Skeleton, mesh: Mesh, options: TemplateOptions | None = None
) -> SkinBoneModel:
    """The skin-bone model of ``skeleton`` over the first frame's ``mesh`` (its ``zncc``, when
    it has one, says which vertices to trust)."""
    zncc = mesh.attributes.get("zncc")
    try:
        return build_model(skeleton, mesh.vertices, mesh.normals, mesh.faces, zncc, options)
    except TrackingError as exc:
        raise TrackingError(f"model from the first frame's mesh: {exc}") from None


def load_mesh(path: Path) -> tuple[Mesh | None, str]:
    """The frame's mesh, or ``None`` and why it cannot be used (no file, empty, unreadable).
    A mesh without ``zncc`` for a method that needs it stays an error
    (:func:`observation_from_mesh`): it is the wrong kind of input for the whole run, not one
    bad frame."""
    if not path.is_file():
        return None, "no mesh"
    try:
        return read_mesh(path), ""
    except (CaptureError, ReconError) as exc:
        return None, str(exc).removeprefix(f"{path}: ")


# Of the model's size (its box's diagonal at the first frame; 19 cm for a standing adult):
# how far a connected part of a later mesh may lie from the body at the previous frame and
# still be the subject's (a limb cut off by the reconstruction, a fast hand at 30 frames per
# second); the visual hull of four cameras puts phantom parts 0.3-1 m away (docs/skeleton.md).
REACH_SHARE = 0.1


def near_the_subject(
    mesh: Mesh, model: SkinBoneModel, pose: Pose, space: PoseSpace | None = None
) -> Mesh:
    """``mesh`` without its connected parts of which no vertex comes within a tenth of the
    model's size (:data:`REACH_SHARE`) of the model posed at ``pose`` (the previous frame's),
    nor those of which most vertices are away from the body (farther than a quarter of the
    stature from every bone posed at ``pose``: :func:`tracking.template.away_from_body`), as
    the phantom of two facing views that reaches the body from a metre away, but for the part
    with the most vertices within reach; unchanged when that would leave nothing."""
    labels = connected_parts(mesh)
    space = space or PoseSpace(model.skeleton)
    posed, _ = model.posed(*space.bone_transforms(pose))
    _, distance = KnnIndex(posed).nearest(mesh.vertices)
    size = float(np.linalg.norm(model.vertices.max(axis=0) - model.vertices.min(axis=0)))
    parts = labels.max() + 1
    reached = np.bincount(labels[distance <= REACH_SHARE * size], minlength=parts)
    bones = space.joints(pose)[model.skeleton.bones]
    away = away_from_body(model.skeleton, segment_distances(mesh.vertices, bones))
    phantom = np.bincount(labels, weights=away, minlength=parts) > 0.5 * np.bincount(labels)
    phantom[np.argmax(reached)] = False  # the part most of the body is on stays, whatever else
    keep = ((reached > 0) & ~phantom)[labels]
    if keep.all() or not keep.any():
        return mesh
    return mesh.submesh(keep[mesh.faces].all(axis=1))


def connected_parts(mesh: Mesh) -> np.ndarray:
    """``(N,) int``: the connected part of each vertex (through the faces' edges)."""
    n, faces = mesh.n_vertices, np.asarray(mesh.faces)
    edges = (faces.ravel(), np.roll(faces, 1, axis=1).ravel())
    graph = coo_matrix((np.ones(faces.size), edges), shape=(n, n))
    return connected_components(graph, directed=False)[1]


def observation_from_mesh(mesh: Mesh, path: Path, options: TrackOptions) -> Observation:
    """The tracker's view of one mesh; ``zncc`` is required when the method uses rho_p."""
    zncc = mesh.attributes.get("zncc")
    if zncc is None and METHODS[options.method][1]:
        raise CaptureError(
            f"{path}: no 'zncc' vertex property, which --method {options.method} needs "
            "(meshes from `mvcap recon` have it; or use --method icp or rho_c)"
        )
    try:
        return Observation(mesh.vertices, mesh.normals, zncc)
    except TrackingError as exc:
        raise CaptureError(f"{path}: {exc}") from None


def without_surroundings(observation: Observation, model: SkinBoneModel) -> Observation:
    """The observation without its points on the first frame's surroundings (what the model
    left out as not the subject: :meth:`SkinBoneModel.subject_points`)."""
    keep = model.subject_points(observation.points)
    if keep.all() or not keep.any():
        return observation
    return Observation(
        observation.points[keep],
        None if observation.normals is None else observation.normals[keep],
        None if observation.zncc is None else observation.zncc[keep],
    )
