"""The skin-bone model: the first frame's mesh, each vertex carried rigidly by its nearest bone."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tracking.errors import TrackingError
from tracking.skeleton import Skeleton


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
    """

    skeleton: Skeleton
    vertices: np.ndarray
    normals: np.ndarray
    faces: np.ndarray
    parts: np.ndarray
    bounds: np.ndarray
    edge: float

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
    skeleton: Skeleton, vertices: np.ndarray, normals: np.ndarray, faces: np.ndarray
) -> SkinBoneModel:
    """Attach each vertex of the mesh at the skeleton's frame to the bone segment nearest to it.

    Args:
        skeleton: joint positions at the mesh's frame, metres.
        vertices: ``(N, 3)`` metres; ``normals``: ``(N, 3)``; ``faces``: ``(F, 3)`` indices.
    """
    vertices = np.asarray(vertices, dtype=np.float64).reshape(-1, 3)
    normals = np.asarray(normals, dtype=np.float64).reshape(-1, 3)
    faces = np.asarray(faces, dtype=np.int64).reshape(-1, 3)
    if len(vertices) == 0:
        raise TrackingError("the model mesh has no vertices")
    if normals.shape != vertices.shape or not np.isfinite(normals).all():
        raise TrackingError("the model mesh needs one finite normal per vertex")
    if len(skeleton.bones) == 0:
        raise TrackingError("the skeleton needs at least one bone to build a model")
    length = np.linalg.norm(normals, axis=1, keepdims=True)
    unit = np.divide(normals, length, out=np.zeros_like(normals), where=length > 0)
    segments = skeleton.positions[skeleton.bones]
    parts = np.argmin(segment_distances(vertices, segments), axis=1)
    order = np.argsort(parts, kind="stable")
    renumber = np.empty_like(order)
    renumber[order] = np.arange(len(order))
    return SkinBoneModel(
        skeleton,
        vertices[order],
        unit[order],
        renumber[faces],
        parts[order],
        np.searchsorted(parts[order], np.arange(len(segments) + 1)),
        mesh_resolution(vertices, faces),
    )


def segment_distances(points: np.ndarray, segments: np.ndarray) -> np.ndarray:
    """``(N, B)`` Euclidean distance (metres) from points ``(N, 3)`` to segments ``(B, 2, 3)``.

    Expanded into matrix products (``|x - a - s ab|^2`` with ``s`` the clipped projection), so
    that no ``(N, B, 3)`` temporaries are needed.
    """
    a, ab = segments[:, 0], segments[:, 1] - segments[:, 0]
    length2 = np.einsum("bi,bi->b", ab, ab)
    along = points @ ab.T - np.einsum("bi,bi->b", a, ab)  # (x - a) . ab
    s = np.clip(along / length2, 0.0, 1.0)
    to_a = np.einsum("ni,ni->n", points, points)[:, None] - 2 * points @ a.T
    to_a += np.einsum("bi,bi->b", a, a)  # |x - a|^2
    squared = to_a - 2 * s * along + s * s * length2
    return np.sqrt(np.maximum(squared, 0.0))


def mesh_resolution(vertices: np.ndarray, faces: np.ndarray) -> float:
    """Median edge length (metres) of a triangle mesh."""
    if len(faces) == 0:
        raise TrackingError("the model mesh has no faces: its resolution is unknown")
    tri = vertices[faces]
    edges = np.linalg.norm(tri - np.roll(tri, 1, axis=1), axis=2)
    return float(np.median(edges))
