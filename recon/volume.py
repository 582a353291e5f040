"""Regular voxel grids carrying a signed field, and their meshing by marching cubes.

A :class:`Volume` is the hand-over format between volumetric stages: the visual hull writes one,
the graph-cut refinement reads it (to find the band inside the hull) and may write its own
labelling back as a field for :func:`mesh_field`. The convention is the same everywhere: the field
is positive inside the object, negative outside, in metres, and the surface is its zero level.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from skimage.measure import marching_cubes

from recon.errors import ReconError
from recon.mesh import Mesh


@dataclass(frozen=True, eq=False)
class Grid:
    """A regular, axis-aligned voxel grid in world coordinates.

    Attributes:
        origin: ``(3,) float64`` world position (metres) of the *centre* of voxel ``(0, 0, 0)``.
        voxel: voxel edge length, metres.
        shape: number of voxels along x, y and z.
    """

    origin: np.ndarray
    voxel: float
    shape: tuple[int, int, int]

    def __post_init__(self):
        origin = np.asarray(self.origin, dtype=np.float64).reshape(3)
        origin.setflags(write=False)
        object.__setattr__(self, "origin", origin)
        object.__setattr__(self, "voxel", float(self.voxel))
        object.__setattr__(self, "shape", tuple(int(n) for n in self.shape))

    def centres(self, index: np.ndarray) -> np.ndarray:
        """World centres ``(N, 3) float64`` (metres) of voxels ``index`` ``(N, 3) int``."""
        return self.origin + np.asarray(index, dtype=np.float64) * self.voxel

    @property
    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """``(lo, hi)``, each ``(3,) float64``: the outer faces of the grid, metres."""
        lo = self.origin - 0.5 * self.voxel
        return lo, lo + np.asarray(self.shape) * self.voxel


@dataclass(frozen=True, eq=False)
class Volume:
    """A signed field on a grid: positive inside the object, negative outside, metres.

    Attributes:
        grid: where the samples are (``field[i, j, k]`` is the value at ``grid.centres``
            of ``(i, j, k)``).
        field: ``grid.shape float32``. Near the zero level the values are exact samples of the
            stage's field (so that marching cubes places the surface to a fraction of a voxel);
            farther away a stage may store conservative bounds instead (the sign is always
            right, the magnitude is at most the true one). Each stage documents its field.
    """

    grid: Grid
    field: np.ndarray

    def __post_init__(self):
        if self.field.shape != self.grid.shape:
            raise ReconError(f"field of shape {self.field.shape} on a grid of {self.grid.shape}")

    @property
    def inside(self) -> np.ndarray:
        """``grid.shape bool``: voxels whose centre is inside the object."""
        return self.field > 0

    def mesh(self) -> Mesh:
        """The zero level of :attr:`field` as a watertight mesh (see :func:`mesh_field`)."""
        return mesh_field(self.grid, self.field)


def mesh_field(grid: Grid, field: np.ndarray, level: float = 0.0) -> Mesh:
    """Marching cubes (Lewiner, scikit-image) of ``field > level`` on ``grid``.

    Args:
        grid: the grid of the samples.
        field: ``grid.shape`` float, positive inside.
        level: iso value, same unit as ``field``.

    Returns:
        A closed, edge-manifold mesh with outward (counter-clockwise) faces and area-weighted
        vertex normals; vertices in world metres, edges up to one voxel long. The field is
        padded with one outside layer, so an object touching the grid's border is closed there.
        Raises :class:`ReconError` when nothing is inside.
    """
    values = np.asarray(field, dtype=np.float32) - np.float32(level)
    if not np.any(values > 0):
        raise ReconError("the volume is empty: no voxel lies inside the object")
    # An exact zero on a sample gives zero-area triangles; move it inside by a hair.
    values[values == 0] = np.finfo(np.float32).tiny
    padded = np.pad(values, 1, constant_values=-grid.voxel)
    vertices, faces, _, _ = marching_cubes(padded, 0.0, allow_degenerate=False)
    world = grid.origin + (vertices.astype(np.float64) - 1.0) * grid.voxel
    # scikit-image orients faces towards increasing values, i.e. inwards for this convention.
    return Mesh(world, faces[:, ::-1]).with_vertex_normals()
