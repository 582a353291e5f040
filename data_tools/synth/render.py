"""Headless ray-cast rendering of a capsule body with Open3D's RaycastingScene."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import open3d as o3d

from data_tools.synth.body import CapsuleBody, Pose
from recon.camera import Camera


@dataclass(frozen=True)
class Lighting:
    """Lambertian shading: ``albedo * (ambient + sum_i intensity_i * max(0, n . l_i))``.

    Attributes:
        ambient: ambient term.
        lights: ``(L, 3)`` unit directions towards the lights (world); ``intensities`` ``(L,)``.
        background: grey level of the backdrop at the top and bottom of each image, in [0, 1].
        noise: standard deviation of the Gaussian sensor noise, in [0, 1] units.
    """

    ambient: float = 0.35
    lights: np.ndarray = field(
        default_factory=lambda: np.array([[0.3, -0.4, 0.866], [-0.6, 0.7, 0.38]])
    )
    intensities: np.ndarray = field(default_factory=lambda: np.array([0.55, 0.3]))
    background: tuple[float, float] = (0.22, 0.32)
    noise: float = 1.5 / 255


class BodyRenderer:
    """Renders one pose of a body into many cameras: RGB images and exact masks."""

    def __init__(self, body: CapsuleBody, edge: float = 0.005):
        self.body = body
        self._meshes = body.reference_meshes(edge)

    def render(
        self, pose: Pose, cameras: list[Camera], lighting: Lighting, rng: np.random.Generator
    ) -> list[tuple[np.ndarray, np.ndarray]]:
        """``[(rgb (H, W, 3) uint8, mask (H, W) bool)]``, one pair per camera.

        The mask is exactly the set of pixels whose centre ray hits the body.
        """
        R, t = self.body.transforms(pose)
        scene = self.scene(pose)
        return [self._render_view(scene, cam, R, t, lighting, rng) for cam in cameras]

    def scene(self, pose: Pose) -> o3d.t.geometry.RaycastingScene:
        """The posed body in a ray-casting scene; geometry id = bone index."""
        R, t = self.body.transforms(pose)
        scene = o3d.t.geometry.RaycastingScene()
        for bone, (v, f) in enumerate(self._meshes):
            posed = (v @ R[bone].T + t[bone]).astype(np.float32)
            scene.add_triangles(o3d.core.Tensor(posed), o3d.core.Tensor(f.astype(np.uint32)))
        return scene

    def _render_view(self, scene, cam: Camera, R, t, lighting: Lighting, rng):
        directions = cam.pixel_grid_rays
        rays = np.hstack([np.broadcast_to(cam.centre, directions.shape), directions])
        hit = scene.cast_rays(o3d.core.Tensor(rays.astype(np.float32)))
        depth = hit["t_hit"].numpy()
        mask = np.isfinite(depth)
        bones = hit["geometry_ids"].numpy()[mask].astype(np.int64)
        points = cam.centre + directions[mask] * depth[mask, None]
        colour = np.empty((mask.sum(), 3))
        for bone in np.unique(bones):
            sel = bones == bone
            reference = (points[sel] - t[bone]) @ R[bone]
            normal = self.body.reference_normals(reference, bone) @ R[bone].T
            shade = (
                lighting.ambient
                + np.clip(normal @ lighting.lights.T, 0, None) @ lighting.intensities
            )
            colour[sel] = self.body.textures[bone].albedo(reference) * shade[:, None]
        top, bottom = lighting.background
        image = np.broadcast_to(
            np.linspace(top, bottom, cam.height)[:, None, None], (cam.height, cam.width, 3)
        ).copy()
        image.reshape(-1, 3)[mask] = colour
        image += rng.normal(scale=lighting.noise, size=image.shape)
        rgb = np.clip(np.rint(image * 255), 0, 255).astype(np.uint8)
        return rgb, mask.reshape(cam.height, cam.width)
