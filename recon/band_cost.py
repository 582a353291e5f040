"""Photo-consistency costs of the voxels of a refinement band.

Each band voxel is seen by the cameras that see the nearest point of the visual hull (the hull
occludes; the normal is the band's, from the hull's distance field), as in Vogiatzis, Torr and
Cipolla (CVPR 2005). Its cost is that of the mean pairwise ZNCC ``c`` of a tangent-plane patch
(:func:`recon.photo_consistency.views_zncc`) at its centre, the paper's

    rho(c) = 1 - exp(-tan(pi/4 (c - 1))^2 / sigma^2)

0 for a perfect match, 1 for no correlation; ``c = -1`` (fewer than two cameras) gives 1.

The voxels next to the outside also get the cost of keeping the hull's *own* surface there
(:func:`hull_surface_cost`), which the paper takes to be the voxel's: ``rho`` of the ZNCC on the
hull surface itself, times how much texture the cameras record there
(:func:`texture_information`). Where the hull is right but a voxel centre half a voxel inside
scores poorly (sharp edges and rims), and where there is no texture to correlate, keeping the
hull then costs little, so that the cut does not round off what photo-consistency cannot judge.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import cv2
import numpy as np
from scipy import ndimage

from checks.numbers import check, positive
from recon.band import Band
from recon.camera import Camera
from recon.errors import ReconError
from recon.photo_consistency import View, ZnccOptions, prepare_views, views_zncc
from recon.visibility import Occluder, VisibilityOptions, point_visibility
from recon.visual_hull import Hull

_FULL_CONNECTIVITY = np.ones((3, 3, 3), dtype=bool)


@dataclass(frozen=True)
class CostOptions:
    """How band voxels are scored (:func:`band_costs`).

    Attributes:
        sigma: width of ``rho(c)`` (default 0.2): ZNCC 0.95 costs 0.02, 0.8 costs 0.46,
            0.5 and below about 1.
        visibility: which cameras see a band voxel (from its nearest hull point).
        zncc: patch sampling and camera pair weights.
    """

    sigma: float = 0.2
    visibility: VisibilityOptions = field(default_factory=VisibilityOptions)
    zncc: ZnccOptions = field(default_factory=ZnccOptions)

    def __post_init__(self):
        check(self, ReconError, sigma=positive(100))


@dataclass(frozen=True, eq=False)
class BandCosts:
    """Per band voxel (``N`` of them): what the cameras say.

    Attributes:
        zncc: ``(N,) float64`` mean pairwise ZNCC at the voxel centre, -1 where fewer than two
            cameras see it.
        n_views: ``(N,) int32`` cameras that see the voxel's nearest hull point.
        cost: ``(N,) float64`` ``rho(zncc)`` in [0, 1].
        surface_cost: ``(N,) float64`` cost per unit area of keeping the hull surface next to
            the voxel (:func:`hull_surface_cost`; 0 for voxels not next to the outside).
    """

    zncc: np.ndarray
    n_views: np.ndarray
    cost: np.ndarray
    surface_cost: np.ndarray


def band_costs(
    hull: Hull,
    band: Band,
    cameras: Sequence[Camera],
    images: Sequence[np.ndarray],
    options: CostOptions = CostOptions(),
    views: Sequence[View] | None = None,
) -> BandCosts:
    """Score the voxels of ``band`` inside ``hull`` with one ``(H, W[, 3])`` image per camera;
    ``views``: the same images already prepared for ``options.zncc``
    (:func:`recon.photo_consistency.prepare_views`), reused instead of preparing them again."""
    if len(cameras) != len(images):
        raise ReconError(f"refinement: {len(cameras)} cameras but {len(images)} images")
    occluder = Occluder.from_mesh(hull.mesh)
    visible = point_visibility(
        band.surface_points, band.normals, cameras, occluder, options.visibility
    )
    views = views if views is not None else prepare_views(cameras, images, options.zncc)
    zncc = views_zncc(band.points, band.normals, visible, views, options.zncc)
    return BandCosts(
        zncc=zncc,
        n_views=visible.sum(axis=1).astype(np.int32),
        cost=photo_cost(zncc, options.sigma),
        surface_cost=hull_surface_cost(hull, band, visible, views, options),
    )


def photo_cost(zncc: np.ndarray, sigma: float) -> np.ndarray:
    """``rho = 1 - exp(-tan(pi/4 (c - 1))^2 / sigma^2)`` ``(N,) float64`` of ZNCC ``c``.

    0 at ``c = 1``, rising to 1 as ``c`` falls to 0 and staying 1 below (``c = -1`` gives
    ``tan(-pi/2)``, an infinite argument: exactly 1).
    """
    c = np.clip(np.asarray(zncc, dtype=np.float64), -1.0, 1.0)
    return 1.0 - np.exp(-(np.tan(np.pi / 4 * (c - 1.0)) ** 2) / sigma**2)


def hull_surface_cost(
    hull: Hull,
    band: Band,
    visible: np.ndarray,
    views: Sequence[View],
    options: CostOptions = CostOptions(),
) -> np.ndarray:
    """``(N,) float64``: cost per unit area of keeping the hull's surface at each band voxel
    next to the outside (0 for the others, which have no link to the outside).

    ``rho`` of the ZNCC at ``x + phi(x) n``, on the hull surface (the hull field ``phi`` is
    exact at these voxels and about the distance to its zero level), times the
    :func:`texture_information` there. Where fewer than two cameras see the voxel there is no
    texture to measure: the cost stays 1 and the ballooning alone keeps the hull.

    Args:
        hull: the visual hull.
        band: its band (``N`` voxels).
        visible: ``(N, C) bool`` which cameras see each band voxel.
        views: the ``C`` prepared views.
    """
    outer = np.flatnonzero(next_to_outside(band))
    normals = band.normals[outer]
    phi = hull.volume.field[tuple(band.index[outer].T)].astype(np.float64)
    points = band.points[outer] + phi[:, None] * normals
    seen = visible[outer]
    rho = photo_cost(views_zncc(points, normals, seen, views, options.zncc), options.sigma)
    window = options.zncc.patch_size * options.zncc.spacing_px
    texture = np.where(seen.sum(axis=1) >= 2, texture_information(points, seen, views, window), 1.0)
    cost = np.zeros(len(band))
    cost[outer] = rho * texture
    return cost


def next_to_outside(band: Band) -> np.ndarray:
    """``(N,) bool``: band voxels with a 26-neighbour outside the hull (or off the grid)."""
    interior = ndimage.binary_erosion(np.pad(band.inside, 1), _FULL_CONNECTIVITY)
    return ~interior[1:-1, 1:-1, 1:-1][tuple(band.index.T)]


def texture_information(
    points: np.ndarray, visibility: np.ndarray, views: Sequence[View], window_px: float
) -> np.ndarray:
    """``(N,) float64`` in [0, 1]: how much texture the cameras that see each point record there.

    Per camera ``s / (s + sigma^2)``, ``s`` the image variance over a ``window_px`` square
    around the point's projection less the noise variance ``sigma^2`` (floored at 0): the best
    ZNCC that two such patches can reach through the noise (their regularised norm,
    :mod:`recon.photo_consistency`). Averaged over the cameras that see the point; 0 where none.

    Args:
        points: ``(N, 3)`` metres.
        visibility: ``(N, C) bool``.
        views: the ``C`` prepared views (:func:`recon.photo_consistency.prepare_views`).
        window_px: window side, pixels.
    """
    total = np.zeros(len(points))
    size = max(3, round(window_px))
    for c, view in enumerate(views):
        rows = np.flatnonzero(visibility[:, c])
        if rows.size == 0:
            continue
        uv, _ = view.camera.project(points[rows])
        u = np.clip(np.rint(np.nan_to_num(uv[:, 0])), 0, view.camera.width - 1).astype(int)
        v = np.clip(np.rint(np.nan_to_num(uv[:, 1])), 0, view.camera.height - 1).astype(int)
        # Only the part of the image around the points, with a window's margin: the same values.
        u0, v0 = max(u.min() - size, 0), max(v.min() - size, 0)
        crop = view.image[v0 : v.max() + size + 1, u0 : u.max() + size + 1]
        s = np.maximum(_local_variance(crop, size) - view.noise**2, 0.0)[v - v0, u - u0]
        total[rows] += s / (s + view.noise**2)
    return total / np.maximum(visibility.sum(axis=1), 1)


def _local_variance(image: np.ndarray, size: int) -> np.ndarray:
    """``(H, W) float32``: variance of ``image`` ``(H, W, K)`` over a square window of
    ``size`` pixels, the mean over its channels."""
    size = (size, size)
    mean = cv2.boxFilter(image, -1, size)
    square = cv2.boxFilter(image * image, -1, size)
    variance = np.maximum(square - mean * mean, 0.0)
    return variance.reshape(image.shape[0], image.shape[1], -1).mean(axis=2)
