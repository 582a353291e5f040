"""Photo-consistency of oriented surface points: mean pairwise ZNCC of tangent-plane patches.

For each point, a square grid of ``patch_size`` x ``patch_size`` samples on its tangent plane,
spaced by the pixel footprint of the finest camera that sees it, is projected into every camera
that sees the point (lens distortion included: the original images are sampled at the distorted
projections) and sampled bilinearly. The patches are made zero-mean and unit-norm, so the dot
product of two of them is their ZNCC; a point's ZNCC is the weighted mean over the pairs of
cameras that see it, and -1 where fewer than two cameras see it.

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
_PAIR_ENTRIES = 1 << 21  # (point, camera, camera) entries per chunk: 16 MiB per float64 array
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
) -> PhotoConsistency:
    """Visibility (occluded by ``mesh`` itself) and ZNCC of every vertex of ``mesh``.

    ``mesh`` needs vertex normals; ``images`` are the cameras' ``(H, W[, 3])`` images;
    ``visibility_options`` defaults to ``VisibilityOptions()``.
    """
    vis = visibility(mesh, cameras, visibility_options or VisibilityOptions())
    zncc = vertex_zncc(mesh.vertices, mesh.normals, vis, cameras, images, options)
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
    # The pair matrices are (chunk, C, C): fewer points per chunk for large rigs.
    chunk = max(1, min(options.chunk, _PAIR_ENTRIES // len(views) ** 2))
    for start in range(0, len(seen), chunk):
        index = seen[start : start + chunk]
        zncc[index] = _chunk_zncc(points[index], normals[index], visibility[index], views, options)
    return zncc


def _chunk_zncc(points, normals, visibility, views, options) -> np.ndarray:
    cameras = [view.camera for view in views]
    spacing = patch_spacing(points, visibility, cameras, options.spacing_px)
    grid = patch_points(points, normals, spacing, options.patch_size)
    depth = grid.shape[1] * views[0].image.shape[2]
    patches = np.zeros((len(points), len(views), depth), dtype=np.float32)
    for c, view in enumerate(views):
        rows = np.flatnonzero(visibility[:, c])
        if rows.size:
            patches[rows, c] = normalised_patches(view, grid[rows])
    weights = pair_weights(points, normals, visibility, cameras, options)
    mean = np.einsum("ncm,ncm->n", weights, pairwise_zncc(patches)) / weights.sum(axis=(1, 2))
    return np.clip(mean, -1.0, 1.0)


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
    sigma = 1.4826 * float(np.median(np.abs(response))) / 6
    return max(sigma, _QUANTISATION_SIGMA)


def patch_spacing(
    points: np.ndarray, visibility: np.ndarray, cameras: Sequence[Camera], spacing_px: float
) -> np.ndarray:
    """``(N,) float64`` metres: ``spacing_px`` pixels of the finest camera that sees each point.

    The footprint of a pixel at depth ``z`` is ``z / f``; taking the smallest over the visible
    cameras keeps every camera's patch at or above one sample per pixel, so none is aliased.
    Points that no camera sees get NaN.
    """
    footprint = np.stack(
        [cam.to_camera(points)[:, 2] / np.sqrt(cam.K[0, 0] * cam.K[1, 1]) for cam in cameras],
        axis=1,
    )
    footprint = np.where(visibility, footprint, np.inf).min(axis=1)
    return np.where(np.isfinite(footprint), spacing_px * footprint, np.nan)


def tangent_frames(normals: np.ndarray) -> np.ndarray:
    """``(N, 2, 3) float64`` two unit vectors orthogonal to each other and to each normal."""
    normals = normals / np.maximum(np.linalg.norm(normals, axis=1, keepdims=True), 1e-300)
    helper = np.zeros_like(normals)
    helper[np.arange(len(normals)), np.argmin(np.abs(normals), axis=1)] = 1.0
    first = np.cross(normals, helper)
    first /= np.linalg.norm(first, axis=1, keepdims=True)
    return np.stack([first, np.cross(normals, first)], axis=1)


def patch_points(
    points: np.ndarray, normals: np.ndarray, spacing: np.ndarray, size: int
) -> np.ndarray:
    """``(N, size * size, 3) float64``: a square grid centred on each point in its tangent plane.

    Args:
        points: ``(N, 3)`` centres, metres.
        normals: ``(N, 3)`` normals of the planes.
        spacing: ``(N,)`` distance between neighbouring samples, metres.
        size: samples per side.
    """
    offsets = np.arange(size) - (size - 1) / 2
    a, b = (g.ravel() for g in np.meshgrid(offsets, offsets, indexing="ij"))
    frames = tangent_frames(normals) * np.asarray(spacing)[:, None, None]
    return (
        points[:, None, :]
        + a[None, :, None] * frames[:, None, 0]
        + b[None, :, None] * frames[:, None, 1]
    )


def sample_view(view: View, points: np.ndarray) -> np.ndarray:
    """``(M, P, K) float32``: ``view``'s image sampled bilinearly at the projections of ``points``.

    Args:
        points: ``(M, P, 3)`` world points, metres, ``M`` at most 32767. Points that do not
            project (behind the camera) take the nearest border pixel, as do those outside.
    """
    m, p, _ = points.shape
    uv, _ = view.camera.project(points.reshape(-1, 3))
    uv = np.nan_to_num(uv, nan=-1.0).astype(np.float32).reshape(m, p, 2)
    samples = cv2.remap(
        view.image,
        uv[..., 0],
        uv[..., 1],
        cv2.INTER_LINEAR,
        borderMode=cv2.BORDER_REPLICATE,
    )
    return samples.reshape(m, p, -1)


def normalised_patches(view: View, points: np.ndarray) -> np.ndarray:
    """``(M, P * K) float64`` zero-mean (per channel), noise-regularised unit patches.

    The dot product of two such patches (:func:`pairwise_zncc`) is their ZNCC, shrunk towards 0
    where a patch has little more texture than noise.

    Args:
        points: ``(M, P, 3)`` patch samples (:func:`patch_points`), metres.
    """
    samples = sample_view(view, points).astype(np.float64)
    centred = (samples - samples.mean(axis=1, keepdims=True)).reshape(len(samples), -1)
    norm2 = np.einsum("ij,ij->i", centred, centred) + centred.shape[1] * view.noise**2
    return centred / np.sqrt(norm2)[:, None]


def pairwise_zncc(patches: np.ndarray) -> np.ndarray:
    """``(N, C, C) float64``: ZNCC between every pair of cameras' patches of each point.

    Args:
        patches: ``(N, C, D)`` :func:`normalised_patches` of ``N`` points in ``C`` cameras
            (zeros where a camera does not see the point).
    """
    return np.matmul(patches, patches.transpose(0, 2, 1), dtype=np.float64)


def pair_weights(
    points: np.ndarray,
    normals: np.ndarray,
    visibility: np.ndarray,
    cameras: Sequence[Camera],
    options: ZnccOptions = ZnccOptions(),
) -> np.ndarray:
    """``(N, C, C) float64`` weight of each camera pair in a point's mean ZNCC; 0 on the diagonal.

    A pair counts when both cameras see the point and their viewing directions there are at
    most ``options.max_pair_angle_deg`` apart (all seeing pairs where no pair is that close),
    with the weight ``(cos a cos b) ** options.foreshortening_power``, ``a`` and ``b`` the
    angles between the normal and the directions to the two cameras.
    """
    towards = np.stack([cam.centre - points for cam in cameras], axis=1)
    towards /= np.linalg.norm(towards, axis=2, keepdims=True)
    # A floor, so that cameras seeing a point edge-on (as a caller's visibility may) still count.
    cosine = np.clip(np.einsum("nk,nck->nc", normals, towards), 1e-3, 1.0)
    single = np.where(visibility, cosine**options.foreshortening_power, 0.0)
    weights = single[:, :, None] * single[:, None, :]
    diagonal = np.arange(len(cameras))
    weights[:, diagonal, diagonal] = 0.0
    close = np.matmul(towards, towards.transpose(0, 2, 1)) >= np.cos(
        np.deg2rad(options.max_pair_angle_deg)
    )
    close_weights = weights * close
    has_close = close_weights.sum(axis=(1, 2)) > 0
    return np.where(has_close[:, None, None], close_weights, weights)
