"""The silhouette constraint of a refinement: what the cameras saw as the subject stays.

A cut may carve a real part whole (a hand next to the torso, where the band reaches through it
and the ballooning of the whole body cannot hold it): its silhouette then shrinks in every view
that saw it apart from the rest. A phantom volume, which is what the cut is for, shrinks no
silhouette when it goes, since in every view the real parts in front of or behind it cover it.
So carved voxels that project onto silhouette pixels the refined volume no longer covers, in
at least ``min_views`` cameras, are put back, until no view loses a silhouette pixel (Sinha
and Pollefeys 2005 keep a point on every silhouette ray; this is that constraint applied after
the cut instead of inside it).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import cv2
import numpy as np
from scipy import ndimage

from checks.numbers import between, check, counts
from recon.band import Band
from recon.camera import Camera
from recon.errors import ReconError

_FACES = ndimage.generate_binary_structure(3, 1)


@dataclass(frozen=True)
class SilhouetteOptions:
    """Options of :func:`keep_silhouettes`.

    Attributes:
        min_views: a carved voxel is put back when it falls on lost silhouette pixels in at
            least this many views (default 2: one view's lost pixels do not say where along
            the ray the part was).
        tolerance: lost pixels nearer than this many projected voxels to the refined
            silhouette's edge are not counted (default 1: a surface moved by a voxel at a rim).
        rounds: how many times the lost pixels are found again after putting voxels back
            (default 3).
    """

    min_views: int = 2
    tolerance: float = 1.0
    rounds: int = 3

    def __post_init__(self):
        check(
            self,
            ReconError,
            min_views=counts(1, 10_000),
            tolerance=between(0, 1000),
            rounds=counts(1, 100),
        )


def keep_silhouettes(
    band: Band,
    carved: np.ndarray,
    cameras: Sequence[Camera],
    options: SilhouetteOptions = SilhouetteOptions(),
) -> np.ndarray:
    """``(N,) bool``: ``carved`` less the band voxels whose removal shrank the silhouettes.

    The silhouettes compared are those of the hull's inside voxels and of what remains after
    the cut, both drawn from their surface voxels' centres grown by a projected voxel.
    """
    shell = band.grid.centres(_shell(band.inside))
    views = [_Window.around(shell, band.grid.voxel, camera) for camera in cameras]
    hull = [view.coverage(shell) for view in views]
    carved = carved.copy()
    for _ in range(options.rounds):
        inside = band.inside.copy()
        inside[tuple(band.index[carved].T)] = False
        kept = band.grid.centres(_shell(inside))
        lost = [view.lost(h, view.coverage(kept), options) for view, h in zip(views, hull)]
        points = band.grid.centres(band.index[carved])
        votes = sum(view.hits(points, image) for view, image in zip(views, lost))
        back = np.asarray(votes) >= options.min_views
        if not back.any():
            break
        carved[np.flatnonzero(carved)[back]] = False
    return carved


def _shell(inside: np.ndarray) -> np.ndarray:
    """``(M, 3) int64`` the inside voxels with an outside face neighbour."""
    return np.argwhere(inside & ~ndimage.binary_erosion(inside, _FACES, border_value=0))


@dataclass(frozen=True)
class _Window:
    """The part of one camera's image that the hull projects into, and a voxel's size there.

    Attributes:
        camera: the camera.
        corner: ``(2,) int64`` pixel ``(x, y)`` of the window's first pixel.
        shape: ``(rows, columns)`` of the window.
        voxel: the median projected size of a voxel edge, pixels.
    """

    camera: Camera
    corner: np.ndarray
    shape: tuple[int, int]
    voxel: float

    @classmethod
    def around(cls, points: np.ndarray, voxel: float, camera: Camera) -> _Window:
        uv, depth = camera.project(points)
        seen = (depth > 0) & np.isfinite(uv).all(axis=1)
        if not seen.any():
            return cls(camera, np.zeros(2, dtype=np.int64), (0, 0), 1.0)
        size = voxel * camera.focal / np.median(depth[seen])
        margin = int(np.ceil(2 * size)) + 1
        low = np.maximum(np.floor(uv[seen].min(axis=0)).astype(np.int64) - margin, 0)
        high = np.minimum(
            np.ceil(uv[seen].max(axis=0)).astype(np.int64) + margin + 1,
            [camera.width, camera.height],
        )
        shape = tuple(int(n) for n in np.maximum(high - low, 0)[::-1])
        return cls(camera, low, shape, size)

    def pixels(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Window pixel ``(M, 2)`` (row, column) of the points that land in it, and which did."""
        uv, depth = self.camera.project(points)
        ok = (depth > 0) & np.isfinite(uv).all(axis=1)
        px = np.zeros((len(points), 2), dtype=np.int64)
        px[ok] = np.rint(uv[ok]).astype(np.int64)[:, ::-1] - self.corner[::-1]
        ok &= (px >= 0).all(axis=1) & (px < self.shape).all(axis=1)
        return px[ok], ok

    def coverage(self, shell: np.ndarray) -> np.ndarray:
        """``shape bool`` the silhouette of a solid from its surface voxel centres."""
        image = np.zeros(self.shape, dtype=bool)
        px, _ = self.pixels(shell)
        image[px[:, 0], px[:, 1]] = True
        if not image.any():
            return image
        grown = cv2.dilate(image.view(np.uint8), _disk(self.voxel / 2))
        return cv2.morphologyEx(grown, cv2.MORPH_CLOSE, _disk(self.voxel)).view(bool)

    def lost(self, hull: np.ndarray, refined: np.ndarray, options: SilhouetteOptions):
        """``shape bool`` hull silhouette pixels the refined one lost, its edge excepted."""
        lost = hull & ~refined
        size = self.voxel * options.tolerance
        if size < 0.5 or not lost.any():
            return lost
        return cv2.morphologyEx(lost.view(np.uint8), cv2.MORPH_OPEN, _disk(size)).view(bool)

    def hits(self, points: np.ndarray, image: np.ndarray) -> np.ndarray:
        """``(M,) int64`` 1 where a point falls on a true pixel of ``image``."""
        hits = np.zeros(len(points), dtype=np.int64)
        px, ok = self.pixels(points)
        hits[ok] = image[px[:, 0], px[:, 1]]
        return hits


def _disk(radius: float) -> np.ndarray:
    """A disk structuring element ``uint8`` of ``radius`` pixels (at least the centre)."""
    r = max(int(np.ceil(radius)), 0)
    y, x = np.mgrid[-r : r + 1, -r : r + 1]
    return (x * x + y * y <= max(radius, 0.5) ** 2).astype(np.uint8)
