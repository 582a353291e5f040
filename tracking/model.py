"""The skin-bone model: the first frame's mesh, each vertex carried rigidly by one bone."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from tracking.capsules import segment_distances
from tracking.errors import TrackingError
from tracking.neighbours import KnnIndex
from tracking.skeleton import Skeleton
from tracking.template import TemplateOptions, apart, filled_surface, fit_body, in_contact


@dataclass(frozen=True, eq=False)
class SkinBoneModel:
    """A mesh in the skeleton's reference pose, every vertex attached to one bone.

    Attributes:
        skeleton: the joint tree at the model's frame (its positions are the rest pose).
        vertices: ``(N, 3) float64`` rest positions, metres.
        normals: ``(N, 3) float64`` unit rest normals.
        faces: ``(F, 3) int64`` triangles (kept for the model's output only).
        parts: ``(N,) int64`` bone index of each vertex, in :attr:`Skeleton.bones` order;
            the vertices are sorted by it, so bone ``b``'s are ``bounds[b]:bounds[b + 1]``.
        bounds: ``(B + 1,) int64``.
        edge: median edge length of the mesh, metres: its resolution, from which the defaults
            of the contact model are derived.
        surroundings: ``(M, 3) float64`` vertices of the first mesh that are not the subject
            (far from every bone: :func:`tracking.template.apart`), metres; later observed
            points near them are not fitted (:meth:`subject_points`).
        zncc_informative: whether the first mesh's ZNCC tells its vertices apart
            (:attr:`tracking.template.TemplateOptions.informative_share`); without, rho_p is
            not used.
    """

    skeleton: Skeleton
    vertices: np.ndarray
    normals: np.ndarray
    faces: np.ndarray
    parts: np.ndarray
    bounds: np.ndarray
    edge: float
    surroundings: np.ndarray = field(default_factory=lambda: np.empty((0, 3)))
    zncc_informative: bool = True

    def subject_points(self, points: np.ndarray) -> np.ndarray:
        """``(N,) bool``: observed points ``(N, 3)`` farther than two model edges from the
        first frame's surroundings (a static chair stays where it was: its points there get
        no weight). Two edges: the same surface reconstructed again lies within about one."""
        if len(self.surroundings) == 0:
            return np.ones(len(points), bool)
        _, distance = KnnIndex(self.surroundings).nearest(points)
        return distance > 2 * self.edge

    @property
    def n_parts(self) -> int:
        return len(self.skeleton.bones)

    def posed(self, R: np.ndarray, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Vertices and normals ``(N, 3)`` moved by the bone transforms ``R (B, 3, 3)``, ``t``."""
        vertices, normals = np.empty_like(self.vertices), np.empty_like(self.normals)
        for b, part in enumerate(self.slices()):
            vertices[part] = self.vertices[part] @ R[b].T + t[b]
            normals[part] = self.normals[part] @ R[b].T
        return vertices, normals

    def slices(self) -> list[slice]:
        """The vertices of each bone, in bone order."""
        return [slice(a, b) for a, b in zip(self.bounds[:-1], self.bounds[1:])]


def build_model(
    skeleton: Skeleton,
    vertices: np.ndarray,
    normals: np.ndarray,
    faces: np.ndarray,
    zncc: np.ndarray | None = None,
    options: TemplateOptions | None = None,
) -> SkinBoneModel:
    """The skin-bone model of the mesh at the skeleton's frame.

    With ``options.fit`` (default), a capsule per bone is fitted to the mesh
    (:mod:`tracking.template`); each vertex goes to the bone whose capsule surface it lies on,
    vertices that are not trusted (low ``zncc``) or lie where parts touch are left out, and the
    capsules fill in the surface the mesh lacks. Without, every vertex goes to its nearest bone
    segment (the paper's model).

    Args:
        skeleton: joint positions at the mesh's frame, metres.
        vertices: ``(N, 3)`` metres; ``normals``: ``(N, 3)``; ``faces``: ``(F, 3)`` indices.
        zncc: ``(N,)`` the vertices' photo-consistency, or ``None`` (every vertex trusted).
    """
    options = options or TemplateOptions()
    vertices = np.asarray(vertices, dtype=np.float64).reshape(-1, 3)
    normals = np.asarray(normals, dtype=np.float64).reshape(-1, 3)
    faces = np.asarray(faces, dtype=np.int64).reshape(-1, 3)
    if len(vertices) == 0:
        raise TrackingError("the model mesh has no vertices")
    if normals.shape != vertices.shape or not np.isfinite(normals).all():
        raise TrackingError("the model mesh needs one finite normal per vertex")
    if len(skeleton.bones) == 0:
        raise TrackingError("the skeleton needs at least one bone to build a model")
    edge = mesh_resolution(vertices, faces)
    length = np.linalg.norm(normals, axis=1, keepdims=True)
    unit = np.divide(normals, length, out=np.zeros_like(normals), where=length > 0)
    distances = segment_distances(vertices, skeleton.positions[skeleton.bones])
    trusted = np.ones(len(vertices), bool) if zncc is None else np.asarray(zncc) >= options.min_zncc
    informative = bool(trusted.mean() >= options.informative_share)
    if not options.fit:
        labels = np.argmin(distances, axis=1)
        return _assembled(skeleton, vertices, unit, faces, labels, edge, None, informative)
    if not informative:
        trusted[:] = True
    body = fit_body(skeleton, vertices, distances, trusted, options.apart_radii)
    labels = body.labels(distances)
    margin = options.contact_edges * edge + options.apart_radii * body.radii[labels]
    surroundings = apart(body, distances, labels, margin)
    keep = (
        trusted & ~surroundings & ~in_contact(body, distances, labels, options.contact_edges * edge)
    )
    remap = np.cumsum(keep) - 1
    kept_faces = remap[faces[keep[faces].all(axis=1)]]
    added, added_normals, added_faces, added_labels = filled_surface(
        body, vertices, unit, keep, edge, options.fill_edges * edge
    )
    return _assembled(
        skeleton,
        np.vstack([vertices[keep], added]),
        np.vstack([unit[keep], added_normals]),
        np.vstack([kept_faces, added_faces + int(keep.sum())]),
        np.concatenate([labels[keep], added_labels]),
        edge,
        vertices[surroundings],
        informative,
    )


def _assembled(
    skeleton: Skeleton,
    vertices: np.ndarray,
    normals: np.ndarray,
    faces: np.ndarray,
    parts: np.ndarray,
    edge: float,
    surroundings: np.ndarray | None = None,
    zncc_informative: bool = True,
) -> SkinBoneModel:
    """The model with its vertices sorted by bone."""
    if len(vertices) == 0:
        raise TrackingError("no vertex of the model mesh can be trusted")
    order = np.argsort(parts, kind="stable")
    renumber = np.empty_like(order)
    renumber[order] = np.arange(len(order))
    return SkinBoneModel(
        skeleton,
        vertices[order],
        normals[order],
        renumber[faces],
        parts[order],
        np.searchsorted(parts[order], np.arange(len(skeleton.bones) + 1)),
        edge,
        np.empty((0, 3)) if surroundings is None else surroundings,
        zncc_informative,
    )


def mesh_resolution(vertices: np.ndarray, faces: np.ndarray) -> float:
    """Median edge length (metres) of a triangle mesh."""
    if len(faces) == 0:
        raise TrackingError("the model mesh has no faces: its resolution is unknown")
    tri = vertices[faces]
    edges = np.linalg.norm(tri - np.roll(tri, 1, axis=1), axis=2)
    return float(np.median(edges))
