"""Tangent-plane patches and the cameras that see them: the sparse geometry of the per-point
ZNCC (:mod:`recon.photo_consistency`).

A point's patch is a square grid on its tangent plane (:func:`tangent_frames`), projected into
a camera linearised about its centre (:func:`patch_pixels`) and sampled bilinearly
(:func:`normalised_patches`). Only the cameras that see a point are sampled
(:class:`Sightlines`, the (point, camera) entries of a visibility matrix), and only pairs of
them are correlated (:func:`camera_pairs`).
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from dataclasses import dataclass

import cv2
import numpy as np

from recon.camera import Camera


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
    def of(
        cls, points: np.ndarray, visibility: np.ndarray, cameras: Sequence[Camera]
    ) -> Sightlines:
        """The entries of ``visibility`` ``(n, C) bool`` for ``points`` ``(n, 3)`` (metres)
        and the ``C`` cameras."""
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

    def by_camera(self, entries: np.ndarray) -> Iterator[tuple[int, np.ndarray]]:
        """``(camera, entries of it)`` for each camera among ``entries`` ``(m,) int64``."""
        cameras = self.camera[entries]
        order = np.argsort(cameras, kind="stable")
        bounds = np.cumsum(np.bincount(cameras))
        for c, (lo, hi) in enumerate(zip(np.r_[0, bounds[:-1]], bounds)):
            if hi > lo:
                yield c, entries[order[lo:hi]]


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


def sample_image(image: np.ndarray, uv: np.ndarray) -> np.ndarray:
    """``(M, P, K) float32``: ``image`` ``(H, W, K) float32`` sampled bilinearly at pixels
    ``uv`` ``(2, M, P)`` float32 (:func:`patch_pixels`), ``M`` at most 32767; outside the
    image, the nearest border pixel."""
    samples = cv2.remap(image, uv[0], uv[1], cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
    return samples.reshape(uv.shape[1], uv.shape[2], -1)


def normalised_patches(image: np.ndarray, noise: float, uv: np.ndarray) -> np.ndarray:
    """``(M, P * K) float32`` zero-mean (per channel), noise-regularised unit patches of
    ``image`` (noise standard deviation ``noise``) at the pixels ``uv`` ``(2, M, P)``.

    The dot product of two such patches is their ZNCC, shrunk towards 0 where a patch has
    little more texture than noise.
    """
    samples = sample_image(image, uv)
    centred = (samples - samples.mean(axis=1, keepdims=True)).reshape(len(samples), -1)
    norm2 = np.einsum("ij,ij->i", centred, centred) + np.float32(centred.shape[1] * noise**2)
    return centred / np.sqrt(norm2)[:, None]
