"""Photo-consistency of oriented surface points: mean pairwise ZNCC of tangent-plane patches.

For each point, a square grid of ``patch_size`` x ``patch_size`` samples on its tangent plane,
spaced by the pixel footprint of the finest camera that sees it, is projected into every camera
that sees the point (lens distortion included: the original images are sampled at the distorted
projections; the projection is linearised across the patch, :func:`recon.patches.patch_pixels`)
and sampled bilinearly. The patches are made zero-mean and unit-norm, so the dot product of two
of them is their ZNCC; a point's ZNCC is the weighted mean over the pairs of cameras that see
it, and -1 where fewer than two cameras see it. The work is sparse (:mod:`recon.patches`):
patches only for the cameras that see a point, products only for the camera pairs that count
(:func:`pair_weights`), a few of the C^2 of each point.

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

from checks.numbers import Range, between, check, counts, positive
from recon.camera import Camera
from recon.errors import ReconError
from recon.mesh import Mesh
from recon.patches import Sightlines, camera_pairs, normalised_patches, patch_pixels, tangent_frames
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
        check(
            self,
            ReconError,
            patch_size=counts(2, 101),
            spacing_px=positive(100),
            max_pair_angle_deg=Range(0, 180, open_low=True),
            foreshortening_power=between(0, 100),
            noise_sigma=between(0, 1),
            chunk=counts(1, _MAX_CHUNK),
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
    samples = options.patch_size**2 * views[0].image.shape[2]
    patches = np.zeros((len(sight.point), samples), dtype=np.float32)
    counted_entries = np.zeros(len(sight.point), dtype=bool)
    counted_entries[first] = counted_entries[second] = True
    for c, rows in sight.by_camera(np.flatnonzero(counted_entries)):
        index = sight.point[rows]
        uv = patch_pixels(cameras[c], points[index], frames[index], options.patch_size)
        patches[rows] = normalised_patches(views[c].image, views[c].noise, uv)
    zncc = np.concatenate(
        [
            np.einsum("ij,ij->i", patches[first[s]], patches[second[s]])
            for s in _slices(len(first), _PAIR_SLICE)
        ]
    )
    point = sight.point[first]
    total = np.bincount(point, weights * zncc, len(points))
    return np.clip(total / np.bincount(point, weights, len(points)), -1.0, 1.0)


def _slices(n: int, size: int):
    return [slice(lo, lo + size) for lo in range(0, n, size)]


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
