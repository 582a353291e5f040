"""The band of voxels inside a visual hull that the graph-cut refinement may carve.

Vogiatzis, Torr and Cipolla (CVPR 2005) look for the true surface in a band between the visual
hull and an inner offset of it; the voxels inside the inner boundary (the *core*) stay inside.
Here the band's depth follows the hull's local thickness, so that thin parts keep a core
whatever the voxel size:

    depth(x) = min(share * R(x), max_voxels * voxel)

``R(x)`` is the neighbourhood half-thickness: the largest distance to the outside over the voxels
within ``max_voxels`` of ``x`` (for a capsule of radius r: r). A web or wedge that the hull spans
between thicker parts (paper-cg's phantom membranes, the ridges along its arms) gets the band of
those parts, deep enough for photo-consistency to carve it; so does a thin real part next to a
thick one, which only the photo-consistency then keeps (docs/reconstruction.md measures the
alternative, the ball-based :func:`local_half_thickness`). A voxel is in the band when its
distance to the nearest outside voxel centre is below ``depth``. The deepest voxel of every
connected part of the hull is always core, so no part lies wholly in the band.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from checks.numbers import check, counts, positive
from recon.errors import ReconError
from recon.volume import Grid, Volume

_NORMAL_SMOOTHING = 1.0  # voxels: Gaussian sigma of the distance field before its gradient
_RADIUS_STEP = 2**0.25  # ratio of successive ball radii in the local thickness


@dataclass(frozen=True)
class BandOptions:
    """How deep the band reaches inside the hull (:func:`inner_band`).

    Attributes:
        share: band depth as a share of the local half-thickness (default 0.5: a part keeps
            the inner half of its radius as core).
        max_voxels: cap on the depth in voxels, and the reach of the neighbourhood thickness
            (default 12), which bounds the cost for thick subjects.
    """

    share: float = 0.5
    max_voxels: int = 12

    def __post_init__(self):
        check(self, ReconError, share=positive(1), max_voxels=counts(1, 1000))


@dataclass(frozen=True, eq=False)
class Band:
    """The voxels a refinement may move outside, with what the photo-consistency needs.

    Attributes:
        grid: the hull's grid.
        inside: ``grid.shape bool``, the hull's inside voxels.
        core: ``grid.shape bool``, inside voxels not in the band (they stay inside).
        index: ``(N, 3) int64`` grid indices of the band voxels.
        depth: ``(N,) float64`` metres, distance from each band voxel centre to the nearest
            voxel centre outside the hull.
        normals: ``(N, 3) float64`` unit outward normals, from the gradient of the hull's
            smoothed signed distance.
    """

    grid: Grid
    inside: np.ndarray
    core: np.ndarray
    index: np.ndarray
    depth: np.ndarray
    normals: np.ndarray

    @property
    def points(self) -> np.ndarray:
        """``(N, 3) float64`` band voxel centres, metres."""
        return self.grid.centres(self.index)

    @property
    def surface_points(self) -> np.ndarray:
        """``(N, 3) float64``: each voxel moved out along its normal by its depth, metres.

        These lie on or just outside the hull surface (within about half a voxel): the points
        whose visibility stands for the voxel's, as in the paper.
        """
        return self.points + self.depth[:, None] * self.normals

    def __len__(self) -> int:
        return len(self.index)


def inner_band(volume: Volume, options: BandOptions = BandOptions()) -> Band:
    """The band of voxels inside the hull ``volume`` (``field > 0`` inside) along its surface."""
    grid, inside = volume.grid, volume.inside
    if not inside.any():
        raise ReconError("the hull volume is empty: nothing to refine")
    voxel = grid.voxel
    to_outside = ndimage.distance_transform_edt(np.pad(inside, 1))[1:-1, 1:-1, 1:-1] * voxel
    reach = options.max_voxels
    half_thickness = ndimage.maximum_filter(to_outside, size=2 * reach + 1)
    band = inside & (to_outside < np.minimum(options.share * half_thickness, reach * voxel))
    band &= ~_deepest_voxels(inside, to_outside)
    index = np.argwhere(band)
    return Band(
        grid=grid,
        inside=inside,
        core=inside & ~band,
        index=index,
        depth=to_outside[band],
        normals=_outward_normals(inside, to_outside, index, voxel),
    )


def local_half_thickness(inside: np.ndarray, voxel: float, largest: float) -> np.ndarray:
    """``inside.shape float32`` metres: the radius of the largest ball in ``inside`` that holds
    each voxel (Hildebrand and Ruegsegger's local thickness, halved), from below; 0 outside.

    The balls are tested on a grid of twice the voxel (every other voxel): a voxel is in the
    opening by a ball of radius r when it lies within r of a voxel whose distance to the outside
    is at least r. Radii grow by 2^(1/4) from 2 voxels up to ``largest`` (metres), so the result
    is within a factor 1.19 and a coarse voxel of the truth, below it (0 for parts thinner than
    2 voxels).
    """
    coarse = inside[::2, ::2, ::2]
    step = 2 * voxel
    depth = ndimage.distance_transform_edt(np.pad(coarse, 1))[1:-1, 1:-1, 1:-1] * step
    thickness = np.zeros(coarse.shape, dtype=np.float32)
    radius = step
    while radius <= largest * _RADIUS_STEP:
        seeds = depth >= radius
        if not seeds.any():
            break
        covered = ndimage.distance_transform_edt(~seeds) * step <= radius
        thickness[covered & coarse] = min(radius, largest)
        radius *= _RADIUS_STEP
    fine = thickness.repeat(2, 0).repeat(2, 1).repeat(2, 2)[tuple(slice(n) for n in inside.shape)]
    return np.where(inside, fine, 0.0).astype(np.float32)


def _deepest_voxels(inside: np.ndarray, to_outside: np.ndarray) -> np.ndarray:
    """``inside.shape bool``: the voxel farthest from the outside in each connected part."""
    labels, count = ndimage.label(inside)
    deepest = np.zeros_like(inside)
    if count:
        positions = ndimage.maximum_position(to_outside, labels, np.arange(1, count + 1))
        deepest[tuple(np.array(positions).T)] = True
    return deepest


def _outward_normals(
    inside: np.ndarray, to_outside: np.ndarray, index: np.ndarray, voxel: float
) -> np.ndarray:
    """``(N, 3)`` unit outward normals at voxels ``index``: minus the gradient of the smoothed
    signed distance (positive inside) by central differences."""
    to_inside = ndimage.distance_transform_edt(~inside) * voxel
    signed = np.pad(np.where(inside, to_outside, -to_inside).astype(np.float32), 1, mode="edge")
    smooth = ndimage.gaussian_filter(signed, _NORMAL_SMOOTHING)
    i, j, k = (index + 1).T
    gradient = np.stack(
        [
            smooth[i + 1, j, k] - smooth[i - 1, j, k],
            smooth[i, j + 1, k] - smooth[i, j - 1, k],
            smooth[i, j, k + 1] - smooth[i, j, k - 1],
        ],
        axis=1,
    ).astype(np.float64)
    length = np.linalg.norm(gradient, axis=1, keepdims=True)
    return np.divide(-gradient, length, out=np.zeros_like(gradient), where=length > 0)
