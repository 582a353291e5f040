"""Legs posed by two-bone inverse kinematics so that the feet stay planted on the floor."""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from tracking.skeleton import Skeleton


def plant_leg(
    skeleton: Skeleton, side: str, root: np.ndarray, rotations: np.ndarray, front: np.ndarray
) -> None:
    """Set the hip and knee rotations (in place) that put the ankle on its spot on the floor.

    The spot is the reference ankle turned with the pelvis about the vertical through the
    reference root: the feet pivot with the body, the sway and dip of the hips bend the knees
    (a spot out of reach would leave the leg straight and the ankle short of it). Joints are
    named ``pelvis``, ``<side>_hip``, ``<side>_knee``, ``<side>_ankle``; the knee bends
    towards ``front`` ``(3,)``, the body's forward direction at rest.
    """
    pelvis, hip, knee, ankle = (
        skeleton.index(n) for n in ("pelvis", f"{side}_hip", f"{side}_knee", f"{side}_ankle")
    )
    rest = skeleton.positions
    hip_at = root + rotations[pelvis] @ (rest[hip] - rest[pelvis])
    l1, l2 = np.linalg.norm(rest[knee] - rest[hip]), np.linalg.norm(rest[ankle] - rest[knee])
    spot = rest[pelvis] + rotations[pelvis] @ (rest[ankle] - rest[pelvis])
    reach = spot - hip_at
    d = min(np.linalg.norm(reach), l1 + l2)
    down = reach / np.linalg.norm(reach)
    forward = rotations[pelvis] @ front
    forward = forward - (forward @ down) * down
    forward /= np.linalg.norm(forward)
    cos_a = np.clip((l1 * l1 + d * d - l2 * l2) / (2 * l1 * d), -1.0, 1.0)
    knee_at = hip_at + l1 * (cos_a * down + np.sqrt(1 - cos_a * cos_a) * forward)
    ankle_at = hip_at + d * down
    rotations[hip] = aim(rest[knee] - rest[hip], knee_at - hip_at, rotations[pelvis])
    rotations[knee] = aim(rest[ankle] - rest[knee], ankle_at - knee_at, rotations[pelvis])
    rotations[ankle] = rotations[knee]


def aim(rest: np.ndarray, target: np.ndarray, base: np.ndarray) -> np.ndarray:
    """``base`` followed by the smallest rotation that takes ``base @ rest`` along ``target``."""
    a = base @ rest
    a, b = a / np.linalg.norm(a), target / np.linalg.norm(target)
    axis = np.cross(a, b)
    angle = np.arctan2(np.linalg.norm(axis), a @ b)
    if angle < 1e-12:
        return base
    return Rotation.from_rotvec(angle * axis / np.linalg.norm(axis)).as_matrix() @ base
