"""Which cameras see which points of a surface: in the image, facing the camera, not occluded.

Occlusion is tested with one shadow ray per (point, camera) pair that passed the cheap tests,
all pairs in one batched Open3D ``RaycastingScene.test_occlusions`` call per chunk. Each ray starts
a little off the surface, along the point's normal, so that it does not hit the triangles
around its own vertex; the offset is a share of the mesh's mean edge length, so it scales with
the tessellation rather than with one scene. ``bench/recon_zncc.py`` compares this with
ray-cast depth maps per camera: the shadow rays are about 70 times faster and agree with the
analytic visibility of a capsule body wherever a ray clears the surface by more than the offset,
where the depth maps (nearest pixel) disagree on 4% of the pairs.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import open3d as o3d

from checks.numbers import Range, between, check
from recon.camera import Camera
from recon.errors import ReconError
from recon.mesh import Mesh

_RAY_CHUNK = 1 << 20  # shadow rays per test_occlusions call: 24 MiB of float32 rays


@dataclass(frozen=True)
class VisibilityOptions:
    """How :func:`visibility` decides that a camera sees a point.

    Attributes:
        margin_px: a visible point projects at least this many pixels inside the image border,
            so that its photo-consistency patch fits (default 4: the half-width of a 7x7 patch
            plus one pixel for bilinear sampling).
        max_angle_deg: largest angle between the outward normal and the direction to the
            camera centre (default 85 degrees); more grazing views squeeze a patch into a
            pixel or two. Views near the limit count little in the ZNCC (``ZnccOptions``).
        offset_edges: shadow rays start this many mean edge lengths off the surface along the
            normal (default 0.5), clear of the triangles around the point's own vertex.
    """

    margin_px: float = 4.0
    max_angle_deg: float = 85.0
    offset_edges: float = 0.5

    def __post_init__(self):
        check(
            self,
            ReconError,
            margin_px=between(0, 10_000),
            max_angle_deg=Range(0, 180, open_low=True),
            offset_edges=between(0, 100),
        )


class Occluder:
    """A triangle surface that blocks the view, ready for batched shadow-ray tests.

    Args:
        vertices: ``(V, 3)`` float positions, metres.
        faces: ``(F, 3)`` int vertex indices.
    """

    def __init__(self, vertices: np.ndarray, faces: np.ndarray):
        vertices = np.asarray(vertices, dtype=np.float64)
        faces = np.asarray(faces, dtype=np.int64)
        if faces.size == 0 or faces.min() < 0 or faces.max() >= len(vertices):
            raise ReconError("occluding mesh has no faces or faces index missing vertices")
        self.edge_length = mean_edge_length(vertices, faces)
        self._scene = o3d.t.geometry.RaycastingScene()
        self._scene.add_triangles(
            o3d.core.Tensor(vertices.astype(np.float32)),
            o3d.core.Tensor(faces.astype(np.uint32)),
        )

    @classmethod
    def from_mesh(cls, mesh: Mesh) -> Occluder:
        return cls(mesh.vertices, mesh.faces)

    def blocked(self, origins: np.ndarray, targets: np.ndarray) -> np.ndarray:
        """``(M,) bool``: whether the surface crosses each segment ``origins`` -> ``targets``.

        Args:
            origins, targets: ``(M, 3)`` float end points, metres.
        """
        rays = np.hstack([origins, targets - origins]).astype(np.float32)
        out = np.empty(len(rays), dtype=bool)
        for start in range(0, len(rays), _RAY_CHUNK):
            chunk = o3d.core.Tensor(rays[start : start + _RAY_CHUNK])
            # Directions span the whole segment, so t = 1 is the target.
            out[start : start + _RAY_CHUNK] = self._scene.test_occlusions(chunk, tfar=1.0).numpy()
        return out


def mean_edge_length(vertices: np.ndarray, faces: np.ndarray) -> float:
    """Mean length (metres) of the triangle edges, each interior edge counted twice."""
    tri = vertices[faces]
    return float(np.linalg.norm(tri - np.roll(tri, 1, axis=1), axis=2).mean())


def visibility(
    mesh: Mesh, cameras: Sequence[Camera], options: VisibilityOptions = VisibilityOptions()
) -> np.ndarray:
    """``(N, C) bool``: camera ``c`` sees vertex ``n`` of ``mesh``, occluded by the mesh itself.

    The mesh needs vertex normals (``Mesh.with_vertex_normals``); a vertex with a zero normal
    is seen by no camera.
    """
    if mesh.normals is None:
        raise ReconError("visibility needs vertex normals: call Mesh.with_vertex_normals() first")
    return point_visibility(mesh.vertices, mesh.normals, cameras, Occluder.from_mesh(mesh), options)


def point_visibility(
    points: np.ndarray,
    normals: np.ndarray,
    cameras: Sequence[Camera],
    occluder: Occluder,
    options: VisibilityOptions = VisibilityOptions(),
) -> np.ndarray:
    """``(N, C) bool``: camera ``c`` sees point ``n`` past ``occluder``.

    Works for any oriented points near the occluding surface (mesh vertices, voxel centres of
    a band with normals from the field's gradient).

    Args:
        points: ``(N, 3)`` float positions, metres.
        normals: ``(N, 3)`` float unit outward normals.
        cameras: the ``C`` cameras.
        occluder: the surface that may hide points (usually the one they lie on).
    """
    points, normals = _checked_points(points, normals)
    candidates = np.stack([in_view(points, normals, cam, options) for cam in cameras], axis=1)
    index, cam_index = np.nonzero(candidates)
    centres = np.stack([cam.centre for cam in cameras])
    origins = points[index] + options.offset_edges * occluder.edge_length * normals[index]
    seen = candidates.copy()
    seen[index, cam_index] = ~occluder.blocked(origins, centres[cam_index])
    return seen


def in_view(
    points: np.ndarray, normals: np.ndarray, cam: Camera, options: VisibilityOptions
) -> np.ndarray:
    """``(N,) bool``: inside ``cam``'s image with the margin and facing it (no occlusion test).

    Args:
        points: ``(N, 3) float64`` positions, metres.
        normals: ``(N, 3) float64`` unit outward normals.
    """
    uv, _ = cam.project(points)
    towards = cam.centre - points
    towards /= np.linalg.norm(towards, axis=1, keepdims=True)
    facing = np.einsum("ij,ij->i", normals, towards) > np.cos(np.deg2rad(options.max_angle_deg))
    return cam.in_image(uv, options.margin_px) & facing


def _checked_points(points, normals) -> tuple[np.ndarray, np.ndarray]:
    points = np.asarray(points, dtype=np.float64)
    normals = np.asarray(normals, dtype=np.float64)
    if points.ndim != 2 or points.shape[1] != 3 or normals.shape != points.shape:
        raise ReconError(
            f"points and normals must both be (N, 3), got {points.shape} and {normals.shape}"
        )
    return points, normals
