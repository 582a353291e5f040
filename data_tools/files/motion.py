"""A tracked skeleton's motion as the exporters take it (BVH, glTF, C3D), in the axes and units
a consumer expects.

mvcap's world is right-handed, +Z up, metres. Y-up files (most BVH consumers, glTF by its
specification) hold ``A p`` for a world point ``p``, with ``A`` the quarter turn about +X that
takes +Z to +Y and +Y to -Z: Blender's importers, told Up ``Y`` and Forward ``-Z`` (their
defaults), turn it back.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from data_tools.errors import CaptureError
from tracking.kinematics import joint_positions, world_rotations
from tracking.skeleton import Skeleton

# file axes <- world axes
AXES = {"z": np.eye(3), "y": np.array([[1.0, 0, 0], [0, 0, 1], [0, -1, 0]])}
UNITS = {"m": 1.0, "cm": 100.0, "mm": 1000.0}


@dataclass(frozen=True, eq=False)
class Motion:
    """Attributes:
    skeleton: joint names, tree and reference positions ``(J, 3)`` (file units and axes).
    roots: ``(T, 3) float64`` root joint position per frame.
    local: ``(T, J, 3, 3) float64`` each joint's rotation relative to its parent (the root's
        relative to the file's axes), in the skeleton's reference pose.
    times: ``(T,) float64`` seconds from the first frame, increasing.
    """

    skeleton: Skeleton
    roots: np.ndarray
    local: np.ndarray
    times: np.ndarray

    def joints(self) -> np.ndarray:
        """``(T, J, 3)`` joint positions per frame (file units and axes)."""
        return np.stack(
            [
                joint_positions(self.skeleton, root, world_rotations(self.skeleton, local))
                for root, local in zip(self.roots, self.local)
            ]
        )

    @property
    def frame_time(self) -> float:
        """Seconds per frame for formats with a fixed rate (BVH, C3D): the median step, as the
        frames are evenly spaced unless frame numbers are missing from the capture."""
        return float(np.median(np.diff(self.times))) if len(self.times) > 1 else 0.04


def frame_times(frames: list[str], fps: float) -> np.ndarray:
    """``(T,)`` seconds of each frame from the first: frame number ``n`` is at ``n / fps``."""
    numbers = np.array([int(f) for f in frames], dtype=np.float64)
    return (numbers - numbers[0]) / fps


def in_axes(motion: Motion, up: str = "z", units: str = "m") -> Motion:
    """``motion`` (mvcap's axes, metres) with ``up`` (``z`` or ``y``) and ``units``
    (``m``, ``cm``, ``mm``)."""
    if up not in AXES:
        raise CaptureError(f"up {up!r}: expected one of {', '.join(AXES)}")
    if units not in UNITS:
        raise CaptureError(f"units {units!r}: expected one of {', '.join(UNITS)}")
    A, scale = AXES[up], UNITS[units]
    sk = motion.skeleton
    skeleton = Skeleton(sk.names, sk.parents, scale * sk.positions @ A.T)
    local = np.einsum("ab,tjbc,dc->tjad", A, motion.local, A)
    return Motion(skeleton, scale * motion.roots @ A.T, local, motion.times)
