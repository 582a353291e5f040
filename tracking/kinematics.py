"""Forward kinematics of a skeleton: joint rotations to joint positions and bone transforms.

A pose is the root joint's position and one world rotation ``G_j`` per joint. The bone from joint
``p`` to its child moves rigidly with ``G_p``: a point ``x`` of the reference (skeleton) frame goes
to ``G_p (x - x_p) + y_p``, where ``x_p``/``y_p`` are the joint's reference and posed positions.
"""

from __future__ import annotations

import numpy as np

from tracking.skeleton import Skeleton


def world_rotations(skeleton: Skeleton, local: np.ndarray) -> np.ndarray:
    """Chain local joint rotations ``(J, 3, 3)`` (relative to the parent) into world rotations."""
    world = np.empty_like(local, dtype=np.float64)
    for j, parent in enumerate(skeleton.parents):
        world[j] = local[j] if parent < 0 else world[parent] @ local[j]
    return world


def local_rotations(skeleton: Skeleton, world: np.ndarray) -> np.ndarray:
    """Inverse of :func:`world_rotations`: ``L_j = G_parent^T G_j``."""
    local = np.array(world, dtype=np.float64)
    children = skeleton.parents >= 0
    local[children] = np.swapaxes(world[skeleton.parents[children]], 1, 2) @ world[children]
    return local


def joint_positions(skeleton: Skeleton, root_position: np.ndarray, world: np.ndarray) -> np.ndarray:
    """Posed joint positions ``(J, 3) float64``, metres, from world rotations ``(J, 3, 3)``."""
    rest = skeleton.positions
    posed = np.empty_like(rest)
    for j, parent in enumerate(skeleton.parents):
        if parent < 0:
            posed[j] = root_position
        else:
            posed[j] = posed[parent] + world[parent] @ (rest[j] - rest[parent])
    return posed


def bone_transforms(
    skeleton: Skeleton, root_position: np.ndarray, world: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Rigid transform of each bone, ``x_posed = R_b @ x_rest + t_b``.

    Returns:
        ``R``: ``(B, 3, 3) float64``; ``t``: ``(B, 3) float64`` metres, bones in
        :attr:`Skeleton.bones` order.
    """
    posed = joint_positions(skeleton, root_position, world)
    parent = skeleton.bones[:, 0]
    R = world[parent]
    t = posed[parent] - np.einsum("bij,bj->bi", R, skeleton.positions[parent])
    return R, t
