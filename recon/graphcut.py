"""Photo-consistency refinement of a visual hull by volumetric graph cuts.

Vogiatzis, Torr and Cipolla, "Multi-view stereo via volumetric graph-cuts" (CVPR 2005): the
surface is the minimum of

    E(S) = integral over S of rho(x) dA  -  lambda * volume inside S

over the surfaces S in a band inside the visual hull (:mod:`recon.band`), found exactly by a
minimum s-t cut of the band's voxel graph (PyMaxflow):

* ``rho`` is the photo-consistency cost per band voxel (:mod:`recon.band_cost`), from the
  mean pairwise ZNCC of the cameras that see the nearest hull point.
* Each pair of 26-neighbours in the band is joined by an edge of weight
  ``w_k (rho_i + rho_j) / 2``, ``w_k`` the Cauchy-Crofton weight of its direction
  (:func:`crofton_weights`, Boykov and Kolmogorov, ICCV 2003), so that a cut's weight is the
  integral of ``rho`` over the surface it cuts. Band voxels next to the core are tied to the
  source (the inside) by the same weights; those next to the outside to the sink, weighted by
  the cost of keeping the hull surface there (:func:`recon.band_cost.hull_surface_cost`;
  the paper uses the voxel's own ``rho``).
* The ballooning term ties every band voxel to the source by ``lambda * voxel**3``, with
  ``lambda = balloon * A / V``, the hull's area over its volume (:func:`ballooning`). With no
  evidence (``rho = 1``) a sphere or a cube whose inner half is core keeps its hull for
  ``lambda > 0.86 A / V`` (sphere of radius r: ``4 pi r^2 - lambda 4/3 pi r^3`` at r against
  r/2, with ``A / V = 3 / r``) and a cylinder for ``lambda > 0.67 A / V``: the default
  ``balloon = 1`` keeps unseen surface out at the hull, as the paper does (phantom volumes
  remain), and lets it move in where a consistent surface lies below an inconsistent hull.
  A part much thinner than the hull's average needs more: ``RefineOptions(thin_parts=True)``
  raises each voxel's ``lambda`` to at least ``balloon * 2 / T``, ``T`` the local
  half-thickness (:func:`recon.band.local_half_thickness`), the ratio of a cylinder of radius
  ``T``. That keeps thin real parts that photo-consistency cannot confirm, and also the thin
  phantom webs it would carve: off by default (docs/reconstruction.md).

Parts of the inside that the cut separates from the core are dropped, and the labelling is
meshed smoothly (:func:`refined_field`): where nothing was carved the field, and so the mesh, is
the hull's.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from functools import cache

import maxflow
import numpy as np
from scipy import ndimage

from checks.numbers import between, check, positive
from recon.band import Band, BandOptions, inner_band, local_half_thickness
from recon.band_cost import BandCosts, CostOptions, band_costs
from recon.camera import Camera
from recon.errors import ReconError
from recon.mesh import Mesh
from recon.photo_consistency import View
from recon.silhouette_keep import SilhouetteOptions, keep_silhouettes
from recon.visual_hull import Hull
from recon.volume import Volume

_SPHERE_SAMPLES = 200_000  # directions that measure the Crofton solid angles
_FULL_CONNECTIVITY = np.ones((3, 3, 3), dtype=bool)


@dataclass(frozen=True)
class RefineOptions:
    """Options of :func:`refine`.

    Attributes:
        band: how deep the band reaches (:class:`recon.band.BandOptions`).
        cost: how its voxels are scored (:class:`recon.band_cost.CostOptions`).
        balloon: ``lambda`` over the hull's area-to-volume ratio (default 1: see the module
            notes; measured against 0.5 and 1.5 in docs/reconstruction.md).
        smoothing: Gaussian sigma, voxels, of the carved labelling before marching cubes
            (default 1: no staircase, edges of about a voxel).
        thin_parts: raise the ballooning of thin parts to that of a cylinder of their local
            half-thickness (default False; see the module notes).
        silhouettes: put back what the cut carved from the cameras' silhouettes
            (:func:`recon.silhouette_keep.keep_silhouettes`); ``None`` keeps the cut as it is.
    """

    band: BandOptions = field(default_factory=BandOptions)
    cost: CostOptions = field(default_factory=CostOptions)
    balloon: float = 1.0
    smoothing: float = 1.0
    thin_parts: bool = False
    silhouettes: SilhouetteOptions | None = field(default_factory=SilhouetteOptions)

    def __post_init__(self):
        check(self, ReconError, balloon=between(0, 100), smoothing=positive(100))


@dataclass(frozen=True, eq=False)
class Refinement:
    """The refined surface and what decided it.

    Attributes:
        mesh: watertight mesh with outward faces and vertex normals, metres.
        volume: the refined field on the hull's grid (positive inside, metres).
        band: the band the cut worked in (``N`` voxels).
        costs: the band voxels' ZNCC, views and costs.
        carved: ``(N,) bool``: the band voxel was inside the hull and is outside the surface.
        balloon: ``(N,) float64`` ``lambda`` of each band voxel, the ballooning per unit volume,
            1/m (cost per m^2 over m^3).
    """

    mesh: Mesh
    volume: Volume
    band: Band
    costs: BandCosts
    carved: np.ndarray
    balloon: np.ndarray


def refine(
    hull: Hull,
    cameras: Sequence[Camera],
    images: Sequence[np.ndarray],
    options: RefineOptions = RefineOptions(),
    views: Sequence[View] | None = None,
) -> Refinement:
    """Carve the photo-inconsistent parts of ``hull`` (one ``(H, W[, 3])`` image per camera;
    ``views``: the images already prepared for ``options.cost.zncc``, see
    :func:`recon.band_cost.band_costs`).

    Raises :class:`ReconError` when the images do not match the cameras.
    """
    band = inner_band(hull.volume, options.band)
    costs = band_costs(hull, band, cameras, images, options.cost, views)
    balloon = ballooning(hull.mesh, band, options.balloon, options.thin_parts)
    carved = cut_band(band, costs.cost, balloon, costs.surface_cost)
    if options.silhouettes is not None:
        carved = keep_silhouettes(band, carved, cameras, options.silhouettes)
    volume = Volume(band.grid, refined_field(hull.volume, band, carved, options.smoothing))
    return Refinement(volume.mesh(), volume, band, costs, carved, balloon)


def ballooning(
    hull: Mesh, band: Band, balloon: float = 1.0, thin_parts: bool = False
) -> np.ndarray:
    """``(N,) float64`` ``lambda`` (1/m) of each band voxel: ``balloon`` times the area over the
    volume of the closed mesh ``hull``; with ``thin_parts`` at least ``balloon * 2 / T``, ``T``
    the voxel's local half-thickness."""
    tri = hull.vertices[hull.faces]
    cross = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    area = 0.5 * np.linalg.norm(cross, axis=1).sum()
    volume = np.einsum("ij,ij->", tri[:, 0], cross) / 6
    if not volume > 0:
        raise ReconError("the hull mesh encloses no volume: is it closed and outward facing?")
    ratio = np.full(len(band), area / volume)
    if thin_parts:
        largest = 2 * volume / area  # thicker parts have 2 / T below area / volume
        thickness = local_half_thickness(band.inside, band.grid.voxel, largest)
        radius = np.maximum(thickness[tuple(band.index.T)], band.depth)
        ratio = np.maximum(ratio, 2 / radius)
    return balloon * ratio


def cut_band(
    band: Band,
    cost: np.ndarray,
    balloon: float | np.ndarray,
    surface_cost: np.ndarray | None = None,
) -> np.ndarray:
    """``(N,) bool``: the band voxels outside the minimum cut (carved away).

    Args:
        band: the band (``N`` voxels).
        cost: ``(N,)`` photo-consistency cost ``rho`` per band voxel, per unit area.
        balloon: ``lambda``, 1/m, one for all or ``(N,)`` per band voxel.
        surface_cost: ``(N,)`` cost per unit area of keeping the hull's own surface at each
            band voxel next to the outside (the weight of its links to the sink); default
            ``cost``.

    Parts of the remaining inside that no longer touch the core are carved too: the cut kept
    them only for their volume, cut off from the hull's body.
    """
    if len(band) == 0:
        return np.zeros(0, dtype=bool)
    surface_cost = cost if surface_cost is None else surface_cost
    source = np.full(len(band), balloon * band.grid.voxel**3)
    sink = np.zeros(len(band))
    firsts, seconds, capacities = [], [], []
    neighbours = _neighbour_lookup(band)
    for offset, weight in zip(*crofton_weights(band.grid.voxel)):
        for sign in (1, -1):
            neighbour, inside = neighbours(sign * offset)
            if sign == 1:
                pair = np.flatnonzero(neighbour >= 0)
                firsts.append(pair)
                seconds.append(neighbour[pair])
                capacities.append(weight * 0.5 * (cost[pair] + cost[neighbour[pair]]))
            sink += np.where(~inside, weight * surface_cost, 0.0)
            source += np.where(inside & (neighbour < 0), weight * cost, 0.0)
    graph = maxflow.Graph[float](len(band), sum(len(p) for p in firsts))
    nodes = graph.add_nodes(len(band))
    capacity = np.concatenate(capacities)
    graph.add_edges(np.concatenate(firsts), np.concatenate(seconds), capacity, capacity)
    graph.add_grid_tedges(nodes, source, sink)
    graph.maxflow()
    carved = graph.get_grid_segments(nodes)
    return carved | _cut_off(band, carved)


def _neighbour_lookup(band: Band) -> Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]]:
    """``at(offset)``: for each band voxel, its neighbour at ``offset`` ``(3,) int``, as
    ``(band index or -1, inside the hull)`` ``(N,)`` arrays; off the grid is neither."""
    shape = tuple(np.add(band.grid.shape, 2))
    node_of = np.full(shape, -1, dtype=np.int64)
    node_of[tuple((band.index + 1).T)] = np.arange(len(band))
    node_of, inside = node_of.ravel(), np.pad(band.inside, 1).ravel()
    flat = np.ravel_multi_index(tuple((band.index + 1).T), shape)
    strides = np.array([shape[1] * shape[2], shape[2], 1])

    def at(offset: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        where = flat + int(np.dot(offset, strides))
        return node_of[where], inside[where]

    return at


def _cut_off(band: Band, carved: np.ndarray) -> np.ndarray:
    """``(N,) bool``: band voxels left inside whose 26-connected part holds no core voxel."""
    remaining = band.core.copy()
    kept = band.index[~carved]
    remaining[tuple(kept.T)] = True
    labels, count = ndimage.label(remaining, _FULL_CONNECTIVITY)
    anchored = np.zeros(count + 1, dtype=bool)
    anchored[np.unique(labels[band.core])] = True
    anchored[0] = True
    return ~anchored[labels[tuple(band.index.T)]]


@cache
def crofton_weights(voxel: float) -> tuple[np.ndarray, np.ndarray]:
    """The 13 forward 26-neighbour offsets ``(13, 3) int64`` and their edge weights (m^2).

    Cauchy-Crofton in 3D: the area of a surface is ``1/pi`` times the measure of the lines
    that cross it, counted with multiplicity. The lines along offset ``e_k`` through the voxel
    centres stand for the directions of its cell of the sphere (solid angle ``dOmega_k``, from
    the nearest of the 26 directions) and a cross-section of ``voxel^3 / |e_k|`` each, so a cut
    edge along ``e_k`` weighs ``dOmega_k voxel^2 / (pi |e_k / voxel|)``.
    """
    cube = np.array(list(np.ndindex(3, 3, 3))) - 1
    offsets = cube[[tuple(o) > (0, 0, 0) for o in cube]]
    directions = np.vstack([offsets, -offsets]).astype(np.float64)
    directions /= np.linalg.norm(directions, axis=1, keepdims=True)
    nearest = np.argmax(_fibonacci_sphere(_SPHERE_SAMPLES) @ directions.T, axis=1) % len(offsets)
    # Lines are unoriented: +e_k and -e_k share the half-sphere's 2 pi of directions.
    solid_angle = 2 * np.pi * np.bincount(nearest, minlength=len(offsets)) / _SPHERE_SAMPLES
    weights = solid_angle * voxel**2 / (np.pi * np.linalg.norm(offsets, axis=1))
    offsets.setflags(write=False)
    weights.setflags(write=False)
    return offsets, weights


def _fibonacci_sphere(n: int) -> np.ndarray:
    """``(n, 3)`` nearly uniform unit vectors (the golden-angle spiral)."""
    z = 1 - (2 * np.arange(n) + 1) / n
    azimuth = np.pi * (3 - np.sqrt(5)) * np.arange(n)
    r = np.sqrt(1 - z**2)
    return np.stack([r * np.cos(azimuth), r * np.sin(azimuth), z], axis=1)


def refined_field(hull: Volume, band: Band, carved: np.ndarray, smoothing: float) -> np.ndarray:
    """``grid.shape float32`` metres, positive inside: the hull's field with the carving cut in.

    Around the carved voxels (within ``2 * smoothing + 1`` voxels) the field is the smaller of
    the hull's and the smoothed labelling's (the refined inside blurred by ``smoothing`` voxels,
    its 0.5 level scaled to metres at the step's slope), which places the carved surface midway
    between voxel centres without a staircase. Elsewhere it is the hull's field, exactly.
    """
    grid = hull.grid
    removed = np.zeros(grid.shape, dtype=bool)
    removed[tuple(band.index[carved].T)] = True
    if not removed.any():
        return hull.field.copy()
    inside = (band.inside & ~removed).astype(np.float32)
    step = ndimage.gaussian_filter(inside, smoothing) - np.float32(0.5)
    labelling = step * np.float32(grid.voxel * np.sqrt(2 * np.pi) * smoothing)
    near = ndimage.binary_dilation(removed, _FULL_CONNECTIVITY, iterations=int(2 * smoothing + 1))
    return np.where(near, np.minimum(hull.field, labelling), hull.field).astype(np.float32)
