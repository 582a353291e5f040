"""Ground-truth measurements of a synthetic frame: gaps between parts and phantom volume."""

from __future__ import annotations

import numpy as np

from data_tools.synth.body import CapsuleBody, Pose
from recon.camera import Camera
from tracking.capsules import segments_distance


def part_gap(body: CapsuleBody, pose: Pose, bone_a: int, bone_b: int) -> float:
    """Smallest surface distance (metres) between two capsules; negative when they overlap."""
    segments = body.posed_segments(pose)
    axis_distance = segments_distance(*segments[bone_a], *segments[bone_b])
    return axis_distance - body.radii[bone_a] - body.radii[bone_b]


def phantom_volume(
    body: CapsuleBody,
    pose: Pose,
    cameras: list[Camera],
    masks: list[np.ndarray],
    step: float = 0.02,
    margin: float = 0.02,
) -> float:
    """Volume (m^3) of space farther than ``margin`` outside the body yet inside every silhouette.

    This is the part of the visual hull that no camera can carve away: the phantom volume that
    photo-consistency must flag. Sampled on a grid of ``step`` metres around the body.
    """
    points = body_grid(body, pose, step)
    points = points[inside_silhouettes(points, cameras, masks)]
    outside = body.signed_distance(points, pose) > margin
    return float(outside.sum() * step**3)


def body_grid(body: CapsuleBody, pose: Pose, step: float) -> np.ndarray:
    """``(G, 3)`` points of a grid of ``step`` metres over the posed body and 20 cm around it."""
    joints = body.joints(pose)
    reach = body.radii.max() + 0.2
    lo, hi = joints.min(axis=0) - reach, joints.max(axis=0) + reach
    axes = [np.arange(a, b, step) for a, b in zip(lo, hi)]
    return np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)


def inside_silhouettes(
    points: np.ndarray, cameras: list[Camera], masks: list[np.ndarray]
) -> np.ndarray:
    """``(N,) bool``: the points ``(N, 3)`` that project inside every camera's mask (the visual
    hull); a point outside a camera's image is outside the hull."""
    keep = np.ones(len(points), dtype=bool)
    for cam, mask in zip(cameras, masks):
        candidates = np.flatnonzero(keep)
        uv, _ = cam.project(points[candidates])
        inside = cam.in_image(uv)
        pix = np.rint(uv[inside]).astype(np.int64)
        keep[candidates] = False
        keep[candidates[inside]] = mask[pix[:, 1], pix[:, 0]]
    return keep
