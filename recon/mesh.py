"""Triangle mesh with per-vertex attributes, the unit that reconstruction hands on."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass(eq=False)
class Mesh:
    """A triangle mesh.

    Attributes:
        vertices: ``(N, 3) float64`` positions, metres.
        faces: ``(F, 3) int64`` vertex indices, counter-clockwise seen from outside.
        normals: ``(N, 3) float64`` unit outward vertex normals, or ``None``.
        attributes: per-vertex arrays of length ``N`` (e.g. ``zncc`` float, ``n_views`` int,
            ``part`` int).
    """

    vertices: np.ndarray
    faces: np.ndarray
    normals: np.ndarray | None = None
    attributes: dict[str, np.ndarray] = field(default_factory=dict)

    def __post_init__(self):
        self.vertices = np.asarray(self.vertices, dtype=np.float64).reshape(-1, 3)
        self.faces = np.asarray(self.faces, dtype=np.int64).reshape(-1, 3)
        if self.normals is not None:
            self.normals = np.asarray(self.normals, dtype=np.float64).reshape(-1, 3)

    @property
    def n_vertices(self) -> int:
        return len(self.vertices)

    def volume(self) -> float:
        """The enclosed volume of a closed mesh, in the vertices' unit cubed (the divergence
        theorem: the signed tetrahedra from the origin to each face)."""
        return abs(float(np.linalg.det(self.vertices[self.faces]).sum())) / 6

    def with_vertex_normals(self) -> Mesh:
        """This mesh with area-weighted vertex normals computed from its faces."""
        return Mesh(
            self.vertices,
            self.faces,
            vertex_normals(self.vertices, self.faces),
            dict(self.attributes),
        )

    def submesh(self, face_mask: np.ndarray) -> Mesh:
        """The faces selected by ``face_mask`` ``(F,) bool`` and the vertices they use."""
        faces = self.faces[face_mask]
        used = np.unique(faces)
        remap = np.full(self.n_vertices, -1, dtype=np.int64)
        remap[used] = np.arange(used.size)
        normals = None if self.normals is None else self.normals[used]
        attributes = {key: value[used] for key, value in self.attributes.items()}
        return Mesh(self.vertices[used], remap[faces], normals, attributes)


def vertex_normals(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Area-weighted unit vertex normals ``(N, 3) float64``; zero where a vertex has no face."""
    tri = vertices[faces]
    face_n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    normals = np.zeros_like(vertices, dtype=np.float64)
    for corner in range(3):
        np.add.at(normals, faces[:, corner], face_n)
    length = np.linalg.norm(normals, axis=1, keepdims=True)
    return np.divide(normals, length, out=np.zeros_like(normals), where=length > 0)
