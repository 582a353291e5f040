"""Ground truth for background subtraction: a rendered body and its cast shadow pasted into real
frames of an empty scene, so real sensor noise, compression and lighting stay in the picture."""

from __future__ import annotations

import cv2
import numpy as np
import open3d as o3d

from data_tools.synth.body import Pose
from data_tools.synth.render import BodyRenderer, Lighting
from recon.camera import Camera


def composite(
    renderer: BodyRenderer,
    pose: Pose,
    camera: Camera,
    background: np.ndarray,
    light=(0.3, 0.2, 1.0),
    shadow: float = 0.65,
    floor_z: float = 0.0,
    camouflage: float = 0.0,
    rng: np.random.Generator | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """The body rendered into ``background`` ``(H, W, 3) uint8`` with a shadow on the floor.

    Args:
        light: direction towards the light that casts the shadow (world).
        shadow: brightness of the floor inside the shadow (1 = none); the edge is softened.
        floor_z: height of the floor plane, metres.
        camouflage: share of the background's colour mixed into the body's (0 = none): a hard
            case where the subject wears the colours of the room.

    Returns:
        ``image`` ``(H, W, 3) uint8`` and the true foreground ``mask`` ``(H, W) bool``.
    """
    rng = rng or np.random.default_rng(0)
    rgb, mask = renderer.render(pose, [camera], Lighting(noise=0.0), rng)[0]
    darkening = _shadow(renderer.scene(pose), camera, np.asarray(light, float), floor_z)
    darkening = cv2.GaussianBlur(darkening.astype(np.float32), (0, 0), 2.0)
    image = background.astype(np.float32) * (1 - (1 - shadow) * darkening)[..., None]
    body = (1 - camouflage) * rgb.astype(np.float32) + camouflage * background
    image[mask] = (body + rng.normal(scale=1.0, size=rgb.shape))[mask]
    return np.clip(np.rint(image), 0, 255).astype(np.uint8), mask


def _shadow(scene, camera: Camera, light: np.ndarray, floor_z: float) -> np.ndarray:
    """``(H, W) bool``: pixels that see the floor where the body blocks the light."""
    rays = camera.pixel_grid_rays
    with np.errstate(divide="ignore", invalid="ignore"):
        depth = (floor_z - camera.centre[2]) / rays[:, 2]
    on_floor = np.isfinite(depth) & (depth > 0)
    points = camera.centre + rays[on_floor] * depth[on_floor, None]
    towards = np.broadcast_to(light / np.linalg.norm(light), points.shape)
    cast = np.hstack([points + 1e-3 * towards, towards]).astype(np.float32)
    blocked = scene.test_occlusions(o3d.core.Tensor(cast)).numpy().astype(bool)
    out = np.zeros(len(rays), bool)
    out[np.flatnonzero(on_floor)[blocked]] = True
    return out.reshape(camera.height, camera.width)
