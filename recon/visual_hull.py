"""Visual hull: coarse-to-fine carving of silhouettes, then marching cubes.

The hull is the zero level of the *hull field* ``phi(X)``, the (k+1)-th smallest silhouette field
``phi_c(X)`` (see :mod:`recon.silhouette`) over the cameras, k = ``max_misses``: a point is inside
when it falls outside at most k of the silhouettes of the cameras that see it, and it must be
seen by at least ``min_views`` cameras (else ``phi = -voxel``). ``phi`` is in metres, positive
inside, and varies smoothly across the silhouette cones, so marching cubes at 0 gives a surface
to a fraction of a voxel.

Carving works on an octree-like hierarchy of cubic cells. For each cell, each camera bounds
``phi_c`` over the whole cell from its centre's projection and its projected radius
(:func:`recon.silhouette.field_bounds`); from those, the cell is *inside* (``phi > 0``
everywhere), *outside* (``phi < 0`` everywhere) or *boundary*. Only boundary cells are split in
eight, down to cells of two voxels, whose voxels are then sampled exactly. A first pass over a
cube around the point where the silhouettes' viewing rays meet finds the subject's bounding box;
the second pass carves that box at the voxel size.
"""

from __future__ import annotations

import math
from collections.abc import Iterator, Sequence
from dataclasses import dataclass

import numpy as np

from checks.numbers import check, counts, positive
from recon.camera import Camera
from recon.errors import ReconError
from recon.mesh import Mesh
from recon.silhouette import Silhouette, field_at, field_bounds, silhouette
from recon.volume import Grid, Volume

_HALF_DIAGONAL = math.sqrt(3) / 2
_TOP_LEVEL = 4  # cells of 16 voxels at the top of the fine pass
_SEARCH_VOXELS = 512  # the bounding pass carves at most a 512^3 grid
_SEARCH_TOP_LEVEL = 5
_CHUNK = 1 << 18  # cells bounded at once (memory: about 20 bytes per cell and camera)
_MAX_VOXELS = 400_000_000  # 1.6 GB of float32 field
_AUTO_SIDE = 256  # voxels along the subject's longest side, at least, for voxel="auto"


@dataclass(frozen=True)
class HullOptions:
    """Options of :func:`visual_hull`.

    Attributes:
        voxel: finest voxel edge in metres, or ``"auto"`` (default): ``pixels_per_voxel`` times
            the median over the cameras of their pixel footprint at the subject (distance from
            the camera centre to the subject divided by the focal length; the subject is where
            the viewing rays through the silhouettes' centroids meet), but no finer than a
            256th of the subject's longest side and coarse enough for the memory the caller
            allows; in the calibration's unit, whatever it is (at most 1000 of it).
        pixels_per_voxel: image pixels per voxel edge for ``voxel="auto"``; default 3.
        max_misses: k, how many silhouettes (of the cameras that see it) a point may fall
            outside and still be kept, for noisy masks; default 0.
        min_views: how many cameras must see a point (project it into their image) for it to
            be in the hull; default ``None``: half the cameras rounded up, at least 2 (or 1 with
            a single camera). Must exceed ``max_misses``.
    """

    voxel: float | str = "auto"
    pixels_per_voxel: float = 3.0
    max_misses: int = 0
    min_views: int | None = None

    def __post_init__(self):
        voxel = self.voxel
        if voxel != "auto" and (isinstance(voxel, (str, bool)) or not 0 < float(voxel) <= 1000):
            raise ReconError(
                f"voxel {voxel!r}: expected metres (a positive size, e.g. 0.01) or auto"
            )
        check(
            self,
            ReconError,
            pixels_per_voxel=positive(1000),
            max_misses=counts(0, 10_000),
            min_views=counts(1, 10_000),
        )


@dataclass(frozen=True, eq=False)
class Hull:
    """A visual hull.

    Attributes:
        mesh: watertight triangle mesh with outward faces and vertex normals, metres, edges up
            to one voxel long.
        volume: the hull field on the grid it was carved on (``volume.grid.voxel`` is the voxel
            size). ``field > 0`` is inside. Values are exact samples of ``phi`` on the voxels
            within a voxel or two of the surface (every corner of a cube the surface crosses);
            elsewhere they are the bound that decided the voxel's cell: a lower bound of ``phi``
            inside, an upper bound outside, so the sign is exact and the magnitude no larger
            than the truth.
    """

    mesh: Mesh
    volume: Volume


@dataclass(frozen=True)
class _Rule:
    max_misses: int
    min_views: int
    unseen: float  # phi where fewer than min_views cameras see a point, metres (negative)


def visual_hull(
    cameras: Sequence[Camera],
    masks: Sequence[np.ndarray],
    options: HullOptions = HullOptions(),
    max_voxels: int = _MAX_VOXELS,
) -> Hull:
    """The visual hull of ``masks`` (one ``(H, W) bool`` per camera, foreground True).

    Raises :class:`ReconError` for inconsistent input, silhouettes without a common volume, or a
    voxel so small that the fine grid would exceed ``max_voxels`` (the caller's memory budget;
    the default is 1.6 GB of field), before that grid is allocated.
    """
    sils = _silhouettes(cameras, masks)
    min_views = _min_views(options, len(sils))
    centre = _rays_meeting_point(sils)
    voxel = _voxel(options, cameras, centre)
    lo, hi = _subject_box(sils, centre, voxel, min_views, options.max_misses)
    if options.voxel == "auto":
        voxel = _subject_voxel(lo, hi, voxel, min(max_voxels, _MAX_VOXELS))
    grid = _fine_grid(lo, hi, voxel, min(max_voxels, _MAX_VOXELS))
    rule = _Rule(options.max_misses, min_views, -voxel)
    field, exact = _dense_field(grid, _carve(sils, grid, _TOP_LEVEL, rule))
    _exact_at_surface(sils, grid, field, exact, rule)
    volume = Volume(grid, field)
    return Hull(volume.mesh(), volume)


def auto_voxel_size(
    cameras: Sequence[Camera], centre: np.ndarray, pixels_per_voxel: float = 3.0
) -> float:
    """``pixels_per_voxel`` times the median pixel footprint (metres) of ``cameras`` at ``centre``.

    The footprint of a camera is its distance to ``centre`` ``(3,)`` divided by its mean focal
    length, the width a pixel covers there.
    """
    footprints = [np.linalg.norm(cam.centre - centre) / cam.focal for cam in cameras]
    return float(pixels_per_voxel * np.median(footprints))


# ---------------------------------------------------------------------------- input
def _silhouettes(cameras: Sequence[Camera], masks: Sequence[np.ndarray]) -> list[Silhouette]:
    if len(cameras) == 0 or len(cameras) != len(masks):
        raise ReconError(
            f"visual hull needs one mask per camera: {len(cameras)} cameras, {len(masks)} masks"
        )
    sils = [silhouette(cam, mask) for cam, mask in zip(cameras, masks)]
    if not any((s.sdf > 0).any() for s in sils):
        raise ReconError("every mask is empty: there is no foreground to reconstruct")
    return sils


def _min_views(options: HullOptions, n_cameras: int) -> int:
    default = min(n_cameras, max(2, math.ceil(n_cameras / 2)))
    min_views = default if options.min_views is None else int(options.min_views)
    if not options.max_misses < min_views <= n_cameras:
        raise ReconError(
            f"visual hull: need 0 <= max_misses < min_views <= {n_cameras} cameras, got "
            f"max_misses={options.max_misses}, min_views={min_views}"
        )
    return min_views


def _voxel(options: HullOptions, cameras: Sequence[Camera], centre: np.ndarray) -> float:
    if options.voxel == "auto":
        return auto_voxel_size(cameras, centre, options.pixels_per_voxel)
    return float(options.voxel)


# ---------------------------------------------------------------------------- bounding volume
def _subject_box(
    sils: list[Silhouette], centre: np.ndarray, voxel: float, min_views: int, max_misses: int
) -> tuple[np.ndarray, np.ndarray]:
    """``(lo, hi)`` metres: a box around the hull, from a coarse carving pass.

    The pass carves a cube around ``centre`` as wide as twice the farthest camera's distance
    from there, on a grid of at most 512^3 voxels and none smaller than ``voxel``. The box holds
    the centres of the voxels found inside, grown by one voxel (a feature thinner than that
    voxel that sticks out beyond them could be clipped).
    """
    half = max(float(np.linalg.norm(s.camera.centre - centre)) for s in sils)
    cell = 2**_SEARCH_TOP_LEVEL
    voxels = 2 * half / voxel  # inf for a voxel of a few femtometres
    n = _SEARCH_VOXELS if voxels >= _SEARCH_VOXELS else cell * math.ceil(voxels / cell)
    voxel = 2 * half / n
    grid = Grid(centre - half + 0.5 * voxel, voxel, (n,) * 3)
    rule = _Rule(max_misses, min_views, -voxel)
    lows, highs = [], []
    for level, index, lower, _ in _carve(sils, grid, _SEARCH_TOP_LEVEL, rule):
        first = index[lower > 0] * 2**level  # first voxel of each inside cell
        lows.append(first - 1)
        highs.append(first + 2**level)  # one past its last voxel
    lows, highs = np.concatenate(lows), np.concatenate(highs)
    if len(lows) == 0:
        raise ReconError(
            "the silhouettes have no common volume: check the calibration and the masks"
        )
    lo, hi = lows.min(axis=0), highs.max(axis=0)
    if np.any(lo < 0) or np.any(hi >= n):
        raise ReconError(
            "the visual hull reaches the edge of the volume the cameras surround: are the "
            "masks mostly foreground, or is min_views too small?"
        )
    return grid.centres(lo), grid.centres(hi)


def _rays_meeting_point(sils: list[Silhouette]) -> np.ndarray:
    """``(3,)`` least-squares meeting point of the rays through the silhouettes' centroids."""
    normal_sum, rhs = np.zeros((3, 3)), np.zeros(3)
    for sil in sils:
        rows, cols = np.nonzero(sil.sdf > 0)
        if rows.size == 0:
            continue
        direction = sil.camera.pixel_rays(np.array([[cols.mean(), rows.mean()]]))[0]
        projector = np.eye(3) - np.outer(direction, direction)
        normal_sum += projector
        rhs += projector @ sil.camera.centre
    eigenvalues = np.linalg.eigvalsh(normal_sum)
    if eigenvalues[0] < 1e-6 * eigenvalues[-1]:
        raise ReconError(
            "cannot locate the subject: the views through the silhouettes do not converge "
            "(need at least two cameras with foreground, looking from different directions)"
        )
    return np.linalg.solve(normal_sum, rhs)


def _subject_voxel(lo: np.ndarray, hi: np.ndarray, voxel: float, max_voxels: int) -> float:
    """The auto voxel, no finer than the subject's longest side over ``_AUTO_SIDE`` and coarse
    enough for the grid to fit in ``max_voxels``: both in the calibration's own unit, so
    that a subject in a normalised frame (inside the unit sphere) or in millimetres gets the
    same number of voxels across as one in metres."""
    voxel = max(voxel, float(np.max(hi - lo)) / _AUTO_SIDE)
    cell = 2**_TOP_LEVEL
    while np.prod(np.maximum(np.ceil((hi - lo) / voxel / cell), 1) * cell) > max_voxels:
        voxel *= 1.05
    return voxel


def _fine_grid(lo: np.ndarray, hi: np.ndarray, voxel: float, max_voxels: int) -> Grid:
    """A grid of ``voxel`` over ``lo..hi``, each side a multiple of the top cell size."""
    cell = 2**_TOP_LEVEL
    with np.errstate(over="ignore"):
        sides = np.maximum(np.ceil((hi - lo) / voxel / cell), 1) * cell  # float: may be inf
    if np.prod(sides) > max_voxels:
        raise ReconError(
            f"a {voxel * 100:g} cm voxel needs {' x '.join(f'{n:.4g}' for n in sides)} voxels "
            f"for a {' x '.join(f'{s:.2f}' for s in hi - lo)} m subject, more than the "
            f"{max_voxels / 1e6:.3g} million that fit in the memory there is: use a larger voxel"
        )
    shape = sides.astype(np.int64)
    origin = 0.5 * (lo + hi) - 0.5 * (shape - 1) * voxel
    return Grid(origin, voxel, tuple(shape))


# ---------------------------------------------------------------------------- carving
def _carve(
    sils: list[Silhouette], grid: Grid, top: int, rule: _Rule
) -> Iterator[tuple[int, np.ndarray, np.ndarray, np.ndarray]]:
    """Classify cells from level ``top`` (cells of ``2**top`` voxels) down to single voxels.

    The hull field is only ever needed at voxel centres, so a cell stands for the voxel centres
    in it and is bounded over the ball that holds them. Yields ``(level, index, lower, upper)``
    per level: the cells' integer positions ``(N, 3)`` (in units of their size) and bounds
    ``(N,)`` of ``phi`` over each. At level 0 the bounds are the exact ``phi`` at the voxel
    centres. Cells with ``lower <= 0 <= upper`` are split for the next level.
    """
    shape = np.asarray(grid.shape) // 2**top
    index = np.indices(shape).reshape(3, -1).T
    for level in range(top, 0, -1):
        size = 2**level
        centres = grid.centres(index * size + 0.5 * (size - 1))
        radius = _HALF_DIAGONAL * (size - 1) * grid.voxel
        lower, upper = _hull_bounds(sils, centres, radius, rule)
        yield level, index, lower, upper
        index = _children(index[(lower <= 0) & (upper >= 0)])
    phi = _hull_field(sils, grid.centres(index), rule)
    yield 0, index, phi, phi


def _children(index: np.ndarray) -> np.ndarray:
    """``(8N, 3)`` positions, one level down, of the eight children of cells ``index``."""
    offsets = np.indices((2, 2, 2)).reshape(3, -1).T
    return (2 * index[:, None, :] + offsets[None]).reshape(-1, 3)


def _hull_bounds(
    sils: list[Silhouette], centres: np.ndarray, radius: float, rule: _Rule
) -> tuple[np.ndarray, np.ndarray]:
    """``(lower, upper)`` ``(N,) float64`` bounds of ``phi`` over balls around ``centres``."""
    lower, upper = np.empty(len(centres)), np.empty(len(centres))
    k, m = rule.max_misses, rule.min_views
    for part in _chunks(len(centres)):
        per_camera = [field_bounds(s, centres[part], radius) for s in sils]
        low = np.partition(np.stack([b.lower for b in per_camera]), k, axis=0)[k]
        high = np.partition(np.stack([b.upper for b in per_camera]), k, axis=0)[k]
        enough = np.sum([b.seen for b in per_camera], axis=0) >= m
        too_few = np.sum([b.maybe_seen for b in per_camera], axis=0) < m
        lower[part] = np.where(enough, low, np.minimum(low, rule.unseen))
        upper[part] = np.where(
            too_few, rule.unseen, np.where(enough, high, np.maximum(high, rule.unseen))
        )
    return lower, upper


def _hull_field(sils: list[Silhouette], points: np.ndarray, rule: _Rule) -> np.ndarray:
    """``(N,) float64`` exact hull field ``phi`` at ``points`` ``(N, 3)``, metres."""
    phi = np.empty(len(points))
    k = rule.max_misses
    for part in _chunks(len(points)):
        per_camera = [field_at(s, points[part]) for s in sils]
        value = np.partition(np.stack([p for p, _ in per_camera]), k, axis=0)[k]
        enough = np.sum([seen for _, seen in per_camera], axis=0) >= rule.min_views
        phi[part] = np.where(enough, value, rule.unseen)
    return phi


def _chunks(n: int) -> Iterator[slice]:
    return (slice(start, start + _CHUNK) for start in range(0, n, _CHUNK))


def _dense_field(grid: Grid, cells: Iterator) -> tuple[np.ndarray, np.ndarray]:
    """Each decided cell's bound, and the exact values at level 0, as dense arrays.

    Returns the field ``grid.shape float32`` and ``grid.shape bool``, True where it is exact.
    """
    field = np.empty(grid.shape, dtype=np.float32)
    exact = np.zeros(grid.shape, dtype=bool)
    for level, index, lower, upper in cells:
        decided = (lower > 0) | (upper < 0) if level > 0 else np.ones(len(index), bool)
        size = 2**level
        shape = [n // size for n in grid.shape]
        i, j, k = index[decided].T
        blocks = field.reshape(shape[0], size, shape[1], size, shape[2], size)
        blocks[i, :, j, :, k, :] = np.where(lower > 0, lower, upper)[decided, None, None, None]
        if level == 0:
            exact[i, j, k] = True
    return field, exact


def _exact_at_surface(
    sils: list[Silhouette], grid: Grid, field: np.ndarray, exact: np.ndarray, rule: _Rule
) -> None:
    """Replace bounds by exact values on every corner of a cube the zero level crosses.

    Bounds have the right sign but not the right size, and marching cubes interpolates between
    the corners of the cubes it cuts.
    """
    need = _crossed_cube_corners(field > 0) & ~exact
    index = np.argwhere(need)
    field[tuple(index.T)] = _hull_field(sils, grid.centres(index), rule)


def _crossed_cube_corners(inside: np.ndarray) -> np.ndarray:
    """``inside.shape bool``: voxels at a corner of a cube with inside and outside corners."""
    corners = [
        (
            slice(di, di + inside.shape[0] - 1),
            slice(dj, dj + inside.shape[1] - 1),
            slice(dk, dk + inside.shape[2] - 1),
        )
        for di in (0, 1)
        for dj in (0, 1)
        for dk in (0, 1)
    ]
    any_inside = np.zeros([n - 1 for n in inside.shape], dtype=bool)
    all_inside = np.ones_like(any_inside)
    for corner in corners:
        any_inside |= inside[corner]
        all_inside &= inside[corner]
    crossed = any_inside & ~all_inside
    result = np.zeros_like(inside)
    for corner in corners:
        result[corner] |= crossed
    return result
