"""Photo-consistency of oriented surface points: mean pairwise ZNCC of tangent-plane patches.

For each point, a square grid of ``patch_size`` x ``patch_size`` samples on its tangent plane,
spaced by the pixel footprint of the finest camera that sees it, is projected into every camera
that sees the point (lens distortion included: the original images are sampled at the distorted
projections; the projection is linearised across the patch, :func:`patch_pixels`) and sampled
bilinearly. The patches are made zero-mean and unit-norm, so the dot product of two of them is
their ZNCC; a point's ZNCC is the weighted mean over the pairs of cameras that see it, and -1
where fewer than two cameras see it. The work is sparse: patches only for the cameras that see a
point (:class:`Sightlines`), products only for the camera pairs that count (:func:`camera_pairs`,
:func:`pair_weights`), a few of the C^2 of each point.

Where the paper averages all pairs equally, we weight them (``ZnccOptions``, measured in
docs/reconstruction.md): pairs of cameras more than 45 degrees apart are left out where closer pairs
exist, and each pair counts ``(cos a cos b) ** 2`` for its angles of view ``a``, ``b``. Wide and
grazing pairs shift a patch by several pixels for a surface error of a few millimetres, so with
equal weights a surface that is merely 5 mm off scores as low as a phantom; with the weights the
score falls off over about a centimetre. ``ZnccOptions(max_pair_angle_deg=180,
foreshortening_power=0)`` is the paper's plain mean.

Textureless patches: the norm is regularised with the image noise,
``z = (x - mean) / sqrt(|x - mean|^2 + D sigma^2)`` for ``D`` samples, so a flat patch (a
saturated or black area) correlates 0 with anything instead of dividing by zero, and a patch
with little more than noise counts less. ``sigma`` is estimated from each image.

Grey by default: the luminance carries nearly all the texture of natural and synthetic scenes,
at a third of the sampling cost; ``ZnccOptions(colour=True)`` correlates the RGB channels.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import cv2
import numpy as np

from recon.camera import Camera
from recon.errors import ReconError
from recon.mesh import Mesh
from recon.visibility import VisibilityOptions, visibility

_MAX_CHUNK = 32767  # cv2.remap maps have fewer rows than SHRT_MAX
_SEEN_ENTRIES = 1 << 17  # (point, camera) entries per chunk: 25 MiB of 7x7 float32 patches
_PAIR_SLICE = 1 << 16  # camera pairs per dot-product batch
_QUANTISATION_SIGMA = 1 / (255 * np.sqrt(12))  # noise of 8-bit rounding, in [0, 1] units
_LAPLACIAN = np.array([[1, -2, 1], [-2, 4, -2], [1, -2, 1]], dtype=np.float32)


@dataclass(frozen=True)
class ZnccOptions:
    """How :func:`vertex_zncc` samples and correlates patches.

    Attributes:
        patch_size: samples per side of the square tangent-plane patch (default 7).
        spacing_px: sample spacing in pixels of the finest camera that sees the point
            (default 1: a 7x7 patch covers about 7x7 pixels there, fewer in the others).
        max_pair_angle_deg: only camera pairs whose viewing directions at the point are at
            most this far apart enter the mean (default 45 degrees), where the point has such
            a pair; wider pairs turn a surface error of a few millimetres into a patch shift of
            several pixels, so they would flag as wrong the surface that is merely imprecise.
        foreshortening_power: each pair is weighted by ``(cos a cos b) ** power``, ``a``, ``b``
            the angles between the normal and the two cameras (default 2): grazing views see a
            patch squeezed into few pixels and shifted most by a surface error.
        colour: correlate the RGB channels instead of grey (default False).
        noise_sigma: image noise standard deviation in [0, 1] intensity units, the
            regulariser of textureless patches; ``None`` (default) estimates it per image.
        chunk: points per batch (default 8192; at most 32767), bounds memory.
    """

    patch_size: int = 7
    spacing_px: float = 1.0
    max_pair_angle_deg: float = 45.0
    foreshortening_power: float = 2.0
    colour: bool = False
    noise_sigma: float | None = None
    chunk: int = 8192

    def __post_init__(self):
        if self.patch_size < 2 or self.spacing_px <= 0 or not 0 < self.chunk <= _MAX_CHUNK:
            raise ReconError(
                f"ZnccOptions: need patch_size >= 2, spacing_px > 0 and 0 < chunk <= "
                f"{_MAX_CHUNK}, got {self.patch_size}, {self.spacing_px}, {self.chunk}"
            )

    @property
    def view_key(self) -> tuple:
        """What :func:`prepare_views` depends on: options with the same key share views."""
        return (self.colour, self.noise_sigma)


@dataclass(frozen=True, eq=False)
class View:
    """A camera with its image ready for sampling.

    Attributes:
        camera: the camera.
        image: ``(H, W, K) float32`` intensities in [0, 1], ``K`` 1 (grey) or 3 (RGB).
        noise: noise standard deviation of ``image``, [0, 1] units.
    """

    camera: Camera
    image: np.ndarray
    noise: float


@dataclass(frozen=True, eq=False)
class PhotoConsistency:
    """Per-point results: ``zncc`` ``(N,) float64`` in [-1, 1], ``n_views`` ``(N,) int32``
    (cameras that see the point) and ``visibility`` ``(N, C) bool``."""

    zncc: np.ndarray
    n_views: np.ndarray
    visibility: np.ndarray


def mesh_photo_consistency(
    mesh: Mesh,
    cameras: Sequence[Camera],
    images: Sequence[np.ndarray],
    visibility_options: VisibilityOptions | None = None,
    options: ZnccOptions = ZnccOptions(),
    views: Sequence[View] | None = None,
) -> PhotoConsistency:
    """Visibility (occluded by ``mesh`` itself) and ZNCC of every vertex of ``mesh``.

    ``mesh`` needs vertex normals; ``images`` are the cameras' ``(H, W[, 3])`` images, or
    ``views`` the same already prepared for ``options`` (:func:`prepare_views`);
    ``visibility_options`` defaults to ``VisibilityOptions()``.
    """
    vis = visibility(mesh, cameras, visibility_options or VisibilityOptions())
    views = views if views is not None else prepare_views(cameras, images, options)
    zncc = views_zncc(mesh.vertices, mesh.normals, vis, views, options)
    return PhotoConsistency(zncc, vis.sum(axis=1).astype(np.int32), vis)


def vertex_zncc(
    points: np.ndarray,
    normals: np.ndarray,
    visibility: np.ndarray,
    cameras: Sequence[Camera],
    images: Sequence[np.ndarray],
    options: ZnccOptions = ZnccOptions(),
) -> np.ndarray:
    """Mean pairwise ZNCC ``(N,) float64`` in [-1, 1] of oriented points; -1 if seen by < 2.

    Args:
        points: ``(N, 3)`` positions, metres (mesh vertices, voxel centres, ...).
        normals: ``(N, 3)`` unit normals: the patch lies in the plane they define.
        visibility: ``(N, C) bool``, which cameras see each point (:mod:`recon.visibility`).
        cameras: the ``C`` cameras.
        images: their images, ``(H, W)`` or ``(H, W, 3)`` RGB, uint8 or float in [0, 1].
    """
    return views_zncc(points, normals, visibility, prepare_views(cameras, images, options), options)


def views_zncc(
    points: np.ndarray,
    normals: np.ndarray,
    visibility: np.ndarray,
    views: Sequence[View],
    options: ZnccOptions = ZnccOptions(),
) -> np.ndarray:
    """:func:`vertex_zncc` on views already prepared by :func:`prepare_views` (reuse them)."""
    points = np.asarray(points, dtype=np.float64)
    normals = np.asarray(normals, dtype=np.float64)
    visibility = np.asarray(visibility, dtype=bool)
    if points.shape != normals.shape or points.ndim != 2 or points.shape[1] != 3:
        raise ReconError(f"points and normals must be (N, 3), got {points.shape}, {normals.shape}")
    length = np.linalg.norm(normals, axis=1, keepdims=True)
    normals = np.divide(normals, length, out=np.zeros_like(normals), where=length > 0)
    if visibility.shape != (len(points), len(views)):
        raise ReconError(
            f"visibility must be (points, cameras) = ({len(points)}, {len(views)}), "
            f"got {visibility.shape}"
        )
    zncc = np.full(len(points), -1.0)
    seen = np.flatnonzero(visibility.sum(axis=1) >= 2)
    # Fewer points per chunk for large rigs: the patches are (seen pairs, samples).
    chunk = max(1, min(options.chunk, _SEEN_ENTRIES // len(views)))
    for start in range(0, len(seen), chunk):
        index = seen[start : start + chunk]
        zncc[index] = _chunk_zncc(points[index], normals[index], visibility[index], views, options)
    return zncc


def _chunk_zncc(points, normals, visibility, views, options) -> np.ndarray:
    """Weighted mean ZNCC ``(n,)`` of points that two cameras or more see."""
    cameras = [view.camera for view in views]
    sight = Sightlines.of(points, visibility, cameras)
    spacing = options.spacing_px * np.minimum.reduceat(sight.footprint, sight.starts)
    frames = tangent_frames(normals) * spacing[:, None, None]
    first, second = camera_pairs(sight.point)
    weights = pair_weights(normals, sight, first, second, options)
    counted = weights > 0
    first, second, weights = first[counted], second[counted], weights[counted]
    # Only the entries of pairs that count are sampled (about 90% of them on paper-cg).
    depth = options.patch_size**2 * views[0].image.shape[2]
    patches = np.zeros((len(sight.point), depth), dtype=np.float32)
    counted_entries = np.zeros(len(sight.point), dtype=bool)
    counted_entries[first] = counted_entries[second] = True
    for c, rows in sight.by_camera(np.flatnonzero(counted_entries)):
        index = sight.point[rows]
        uv = patch_pixels(cameras[c], points[index], frames[index], options.patch_size)
        patches[rows] = normalised_patches(views[c], uv)
    zncc = np.concatenate(
        [
            np.einsum("ij,ij->i", patches[first[s]], patches[second[s]])
            for s in _slices(len(first), _PAIR_SLICE)
        ]
    )
    point = sight.point[first]
    total = np.bincount(point, weights * zncc, len(points))
    return np.clip(total / np.bincount(point, weights, len(points)), -1.0, 1.0)


@dataclass(frozen=True, eq=False)
class Sightlines:
    """The (point, camera) pairs of a visibility matrix where the camera sees the point,
    ordered by point, with what the patches and the pair weights need.

    Attributes:
        point, camera: ``(M,) int64`` indices; ``starts``: ``(n,)`` the first entry of each
            point (every point has one or more).
        towards: ``(M, 3) float64`` unit vectors from the point to the camera centre.
        footprint: ``(M,) float64`` metres: one pixel of the camera at the point's depth.
    """

    point: np.ndarray
    camera: np.ndarray
    starts: np.ndarray
    towards: np.ndarray
    footprint: np.ndarray

    @classmethod
    def of(cls, points: np.ndarray, visibility: np.ndarray, cameras: Sequence[Camera]):
        point, camera = np.nonzero(visibility)
        centres = np.stack([cam.centre for cam in cameras])
        towards = centres[camera] - points[point]
        towards /= np.linalg.norm(towards, axis=1, keepdims=True)
        axes = np.stack([cam.R[2] for cam in cameras])
        depth = np.einsum("ij,ij->i", points[point], axes[camera])
        depth += np.array([cam.t[2] for cam in cameras])[camera]
        focal = np.array([np.sqrt(cam.K[0, 0] * cam.K[1, 1]) for cam in cameras])
        starts = np.flatnonzero(np.diff(point, prepend=-1))
        return cls(point, camera, starts, towards, depth / focal[camera])

    def by_camera(self, entries: np.ndarray):
        """``(camera, entries of it)`` for each camera among ``entries`` ``(m,) int64``."""
        cameras = self.camera[entries]
        order = np.argsort(cameras, kind="stable")
        bounds = np.cumsum(np.bincount(cameras))
        for c, (lo, hi) in enumerate(zip(np.r_[0, bounds[:-1]], bounds)):
            if hi > lo:
                yield c, entries[order[lo:hi]]


def _slices(n: int, size: int):
    return [slice(lo, lo + size) for lo in range(0, n, size)]


def camera_pairs(point: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Every pair of entries of the same point in ``point`` ``(M,)`` (sorted): ``(P,) int64``
    indices ``first < second``."""
    counts = np.diff(np.r_[np.flatnonzero(np.diff(point, prepend=-1)), len(point)])
    firsts, seconds = [], []
    for k in range(1, int(counts.max(initial=1))):
        i = np.flatnonzero(point[k:] == point[:-k])
        firsts.append(i)
        seconds.append(i + k)
    if not firsts:
        return np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64)
    return np.concatenate(firsts), np.concatenate(seconds)


def prepare_views(
    cameras: Sequence[Camera], images: Sequence[np.ndarray], options: ZnccOptions = ZnccOptions()
) -> list[View]:
    """Images as ``float32`` grey (or RGB) in [0, 1] with their noise level, one per camera."""
    if len(cameras) != len(images):
        raise ReconError(f"{len(cameras)} cameras but {len(images)} images")
    return [_prepare_view(cam, image, options) for cam, image in zip(cameras, images)]


def _prepare_view(cam: Camera, image: np.ndarray, options: ZnccOptions) -> View:
    image = np.asarray(image)
    if image.shape[:2] != (cam.height, cam.width) or image.ndim not in (2, 3):
        raise ReconError(
            f"camera {cam.name!r}: image of shape {image.shape} does not match the "
            f"calibrated size {cam.width}x{cam.height}"
        )
    scale = 1 / 255 if image.dtype == np.uint8 else 1.0
    pixels = image.astype(np.float32) * np.float32(scale)
    if pixels.ndim == 2:
        pixels = pixels[:, :, None]
    grey = pixels[:, :, 0] if pixels.shape[2] == 1 else cv2.cvtColor(pixels, cv2.COLOR_RGB2GRAY)
    noise = options.noise_sigma if options.noise_sigma is not None else estimate_noise(grey)
    channels = pixels if options.colour and pixels.shape[2] == 3 else grey[:, :, None]
    return View(cam, np.ascontiguousarray(channels), float(noise))


def estimate_noise(grey: np.ndarray) -> float:
    """Noise standard deviation of an ``(H, W)`` float image, in its units.

    Immerkaer's Laplacian-difference estimator made robust with the median, so that texture
    and edges weigh little; never below the noise of 8-bit rounding.
    """
    response = cv2.filter2D(grey.astype(np.float32), -1, _LAPLACIAN)[1:-1, 1:-1]
    # The kernel's squared weights sum to 36: its response to white noise has std 6 sigma.
    sigma = 1.4826 * float(np.median(np.abs(response), overwrite_input=True)) / 6
    return max(sigma, _QUANTISATION_SIGMA)


def tangent_frames(normals: np.ndarray) -> np.ndarray:
    """``(N, 2, 3) float64`` two unit vectors orthogonal to each other and to each normal."""
    normals = normals / np.maximum(np.linalg.norm(normals, axis=1, keepdims=True), 1e-300)
    helper = np.zeros_like(normals)
    helper[np.arange(len(normals)), np.argmin(np.abs(normals), axis=1)] = 1.0
    first = np.cross(normals, helper)
    first /= np.linalg.norm(first, axis=1, keepdims=True)
    return np.stack([first, np.cross(normals, first)], axis=1)


def patch_pixels(cam: Camera, points: np.ndarray, frames: np.ndarray, size: int) -> np.ndarray:
    """``(2, M, size * size) float32``: the ``u`` and ``v`` pixel coordinates of a square grid
    centred on each point in the plane of its two frame vectors.

    The projection is linearised about each centre: the grid's pixels are those of the centre
    plus the secants of the exact projection (lens included) across the patch along its two
    axes. With one pixel per sample the perspective's second-order term at the corners of a
    7x7 patch is about ``9 / f`` px (``f`` the focal length in pixels): 0.007 px at 1415 px,
    against the 1/32 px to which ``cv2.remap`` resolves a position. Five projections per
    patch instead of 49.

    Args:
        points: ``(M, 3)`` centres, metres (world).
        frames: ``(M, 2, 3)`` the grid's two steps per point, metres (world).
        size: samples per side.

    Samples of a patch whose ends do not project (behind the camera) get ``-1``: the nearest
    border pixel.
    """
    half = (size - 1) / 2
    centres = cam.to_camera(points)
    reach = half * np.einsum("mkj,ij->mki", frames, cam.R)  # half the patch, camera axes
    ends = (
        centres[:, None, None, :]
        + np.array([-1.0, 1.0])[None, None, :, None] * reach[:, :, None, :]
    )
    uv = cam.project_camera(np.concatenate([centres, ends.reshape(-1, 3)]))
    centre = uv[: len(points)]
    ends_uv = uv[len(points) :].reshape(len(points), 2, 2, 2)
    steps = (ends_uv[:, :, 1] - ends_uv[:, :, 0]) / (2 * half)  # (M, axis, uv)
    coefficients = np.concatenate([centre[:, None, :], steps], axis=1)  # (M, 3, uv)
    coefficients[~np.isfinite(coefficients).all(axis=(1, 2))] = [[-1.0, -1.0], [0, 0], [0, 0]]
    offsets = np.arange(size) - half
    a, b = (g.ravel() for g in np.meshgrid(offsets, offsets, indexing="ij"))
    basis = np.stack([np.ones_like(a), a, b]).astype(np.float32)  # (3, P)
    planes = np.ascontiguousarray(coefficients.transpose(2, 0, 1), dtype=np.float32)
    # einsum, not @: OpenBLAS threads make this thin product 10x slower on a busy machine.
    return np.einsum("cmk,kp->cmp", planes, basis)


def sample_view(view: View, uv: np.ndarray) -> np.ndarray:
    """``(M, P, K) float32``: ``view``'s image sampled bilinearly at pixels ``uv``
    ``(2, M, P)`` float32 (:func:`patch_pixels`), ``M`` at most 32767; outside the image, the
    nearest border pixel."""
    samples = cv2.remap(view.image, uv[0], uv[1], cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
    return samples.reshape(uv.shape[1], uv.shape[2], -1)


def normalised_patches(view: View, uv: np.ndarray) -> np.ndarray:
    """``(M, P * K) float32`` zero-mean (per channel), noise-regularised unit patches.

    The dot product of two such patches is their ZNCC, shrunk towards 0 where a patch has
    little more texture than noise.

    Args:
        uv: ``(2, M, P)`` float32 pixels of the patch samples (:func:`patch_pixels`).
    """
    samples = sample_view(view, uv)
    centred = (samples - samples.mean(axis=1, keepdims=True)).reshape(len(samples), -1)
    norm2 = np.einsum("ij,ij->i", centred, centred) + np.float32(centred.shape[1] * view.noise**2)
    return centred / np.sqrt(norm2)[:, None]


def pair_weights(
    normals: np.ndarray,
    sight: Sightlines,
    first: np.ndarray,
    second: np.ndarray,
    options: ZnccOptions = ZnccOptions(),
) -> np.ndarray:
    """``(P,) float64`` weight of each camera pair (entries ``first``, ``second`` of
    ``sight``, :func:`camera_pairs`) in its point's mean ZNCC.

    A pair counts when its viewing directions at the point are at most
    ``options.max_pair_angle_deg`` apart (all pairs of a point that has no such pair), with the
    weight ``(cos a cos b) ** options.foreshortening_power``, ``a`` and ``b`` the angles
    between the normal ``(n, 3)`` and the directions to the two cameras.
    """
    # A floor, so that cameras seeing a point edge-on (as a caller's visibility may) still count.
    cosine = np.clip(np.einsum("ij,ij->i", normals[sight.point], sight.towards), 1e-3, 1.0)
    single = cosine**options.foreshortening_power
    weights = single[first] * single[second]
    close = np.einsum("ij,ij->i", sight.towards[first], sight.towards[second]) >= np.cos(
        np.deg2rad(options.max_pair_angle_deg)
    )
    point = sight.point[first]
    has_close = np.bincount(point, close, len(normals)) > 0
    return np.where(has_close[point] & ~close, 0.0, weights)
