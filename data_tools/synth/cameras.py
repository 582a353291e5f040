"""Virtual camera rigs for synthetic captures."""

from __future__ import annotations

import numpy as np

from recon.camera import Camera

XGA = (1024, 768)


def look_at(name: str, centre, target, K: np.ndarray, width: int, height: int) -> Camera:
    """A distortion-free camera at ``centre`` looking at ``target`` with world +Z up."""
    centre, target = np.asarray(centre, float), np.asarray(target, float)
    z = target - centre
    z /= np.linalg.norm(z)
    x = np.cross(z, [0.0, 0.0, 1.0])
    x /= np.linalg.norm(x)
    R = np.stack([x, np.cross(z, x), z])
    return Camera(name, K, None, R, -R @ centre, width, height)


def ring_cameras(
    n: int,
    target,
    distance: float,
    elevations_deg,
    resolution: tuple[int, int] = XGA,
    horizontal_fov_deg: float = 40.0,
    rng: np.random.Generator | None = None,
) -> list[Camera]:
    """``n`` cameras evenly around ``target`` (azimuth), elevations cycling through a list.

    With ``rng``, azimuth, distance and focal length are jittered a little, as in a real studio.
    Focal length is set from the horizontal field of view, so smaller resolutions see the same.
    """
    width, height = resolution
    rng = rng or np.random.default_rng(0)
    elevations = np.deg2rad(np.resize(np.asarray(elevations_deg, float), n))
    azimuths = 2 * np.pi * np.arange(n) / n + rng.uniform(-0.05, 0.05, n)
    distances = distance * (1 + rng.uniform(-0.05, 0.05, n))
    focal = 0.5 * width / np.tan(np.deg2rad(horizontal_fov_deg) / 2)
    cameras = []
    for i in range(n):
        f = focal * (1 + rng.uniform(-0.03, 0.03))
        K = np.array([[f, 0, (width - 1) / 2], [0, f, (height - 1) / 2], [0, 0, 1]])
        offset = distances[i] * np.array(
            [
                np.cos(elevations[i]) * np.cos(azimuths[i]),
                np.cos(elevations[i]) * np.sin(azimuths[i]),
                np.sin(elevations[i]),
            ]
        )
        cameras.append(
            look_at(f"cam{i:02d}", np.asarray(target) + offset, target, K, width, height)
        )
    return cameras
