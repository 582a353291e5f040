"""Measures of a reconstructed mesh: silhouette re-projection and distances to a surface."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import open3d as o3d

from recon.camera import Camera
from recon.mesh import Mesh


def raycasting_scene(mesh: Mesh) -> o3d.t.geometry.RaycastingScene:
    """An Open3D ray-casting scene holding ``mesh``."""
    scene = o3d.t.geometry.RaycastingScene()
    scene.add_triangles(
        o3d.core.Tensor(mesh.vertices.astype(np.float32)),
        o3d.core.Tensor(mesh.faces.astype(np.uint32)),
    )
    return scene


def render_silhouette(scene: o3d.t.geometry.RaycastingScene, camera: Camera) -> np.ndarray:
    """``(H, W) bool``: pixels whose centre ray (lens distortion included) hits the scene."""
    directions = camera.pixel_grid_rays
    rays = np.hstack([np.broadcast_to(camera.centre, directions.shape), directions])
    hit = scene.test_occlusions(o3d.core.Tensor(rays.astype(np.float32)))
    return hit.numpy().reshape(camera.height, camera.width)


def reprojection_iou(
    mesh: Mesh, cameras: Sequence[Camera], masks: Sequence[np.ndarray]
) -> np.ndarray:
    """``(C,) float64``: intersection over union of the mesh's silhouette and each mask."""
    scene = raycasting_scene(mesh)
    ious = []
    for cam, mask in zip(cameras, masks):
        rendered = render_silhouette(scene, cam)
        union = np.count_nonzero(rendered | mask)
        ious.append(np.count_nonzero(rendered & mask) / union if union else 1.0)
    return np.array(ious)


def distance_to_mesh(mesh: Mesh, points: np.ndarray) -> np.ndarray:
    """``(N,) float64`` unsigned distance (metres) from ``points`` ``(N, 3)`` to ``mesh``."""
    scene = raycasting_scene(mesh)
    query = o3d.core.Tensor(np.asarray(points, dtype=np.float32))
    return scene.compute_distance(query).numpy().astype(np.float64)


def sample_surface(mesh: Mesh, spacing: float, rng: np.random.Generator) -> np.ndarray:
    """``(N, 3) float64`` points uniform on ``mesh``'s area, about one per ``spacing**2``."""
    tri = mesh.vertices[mesh.faces]
    area = 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
    count = max(1, round(float(area.sum()) / spacing**2))
    face = rng.choice(len(area), size=count, p=area / area.sum())
    a, b = rng.random((2, count))
    flip = a + b > 1
    a[flip], b[flip] = 1 - a[flip], 1 - b[flip]
    t = tri[face]
    return t[:, 0] + a[:, None] * (t[:, 1] - t[:, 0]) + b[:, None] * (t[:, 2] - t[:, 0])
