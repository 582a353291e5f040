"""The calibrated pinhole camera with OpenCV lens distortion, shared by every stage.

Conventions (the same as OpenCV's):

* world to camera: ``X_cam = R @ X_world + t``, camera looks down +Z, +X right, +Y down;
* pixel coordinates ``(u, v)`` with the centre of the top-left pixel at ``(0, 0)``;
* distortion ``(k1, k2, p1, p2, k3, k4, k5, k6)``, the rational model of ``cv2.projectPoints``;
* metres for every length.
"""

from __future__ import annotations

from dataclasses import dataclass, fields, replace
from functools import cached_property

import cv2
import numpy as np

from checks.numbers import between, within
from recon.errors import CalibrationError

N_DIST = 8
_ORTHO_TOL = 1e-4
# What a calibration may hold, beyond finite: a focal length of 0.001 to 1000 image sizes (a
# 179-degree lens is 0.004, a 1000 mm lens on 4 um pixels 40); a principal point at most two
# image sizes outside the image; a camera at most 1e6 of the calibration's unit from the origin
# (1000 km in metres). Outside them a file holds a wrong unit or garbage, whose projections
# overflow further on.
FOCAL_SIZES = (1e-3, 1e3)
PRINCIPAL_SIZES = 2.0
MAX_TRANSLATION = 1e6


def as_distortion(dist) -> np.ndarray:
    """Pad OpenCV distortion coefficients (0, 4, 5 or 8 of them) to ``(8,) float64``."""
    d = np.asarray(dist if dist is not None else [], dtype=np.float64).ravel()
    if d.size not in (0, 4, 5, 8):
        raise CalibrationError(f"expected 0, 4, 5 or 8 distortion coefficients, got {d.size}")
    return np.concatenate([d, np.zeros(N_DIST - d.size)])


def _check_ranges(where: str, K: np.ndarray, t: np.ndarray, width: int, height: int) -> None:
    """FOCAL_SIZES, PRINCIPAL_SIZES and MAX_TRANSLATION, in one-line errors naming the value."""
    size = max(width, height)
    focal = between(FOCAL_SIZES[0] * size, FOCAL_SIZES[1] * size)
    fx, fy = float(K[0, 0]), float(K[1, 1])
    within(f"{where}: focal lengths", (fx, fy), focal, CalibrationError, "pixels")
    for name, value, extent in (("cx", float(K[0, 2]), width), ("cy", float(K[1, 2]), height)):
        near = between(-PRINCIPAL_SIZES * extent, (1 + PRINCIPAL_SIZES) * extent)
        within(f"{where}: {name}", value, near, CalibrationError, f"pixels, image {width}x{height}")
    distance = float(np.linalg.norm(t))
    far = between(0, MAX_TRANSLATION)
    within(f"{where}: |t|", distance, far, CalibrationError, "the calibration's unit")


@dataclass(frozen=True, eq=False)
class Camera:
    """A calibrated camera.

    Attributes:
        name: camera name, unique in a capture (e.g. ``"cam00"``).
        K: ``(3, 3) float64`` intrinsic matrix in pixels.
        dist: ``(8,) float64`` OpenCV distortion ``(k1, k2, p1, p2, k3, k4, k5, k6)``.
        R: ``(3, 3) float64`` world-to-camera rotation.
        t: ``(3,) float64`` world-to-camera translation, metres.
        width, height: image size in pixels.
    """

    name: str
    K: np.ndarray
    dist: np.ndarray
    R: np.ndarray
    t: np.ndarray
    width: int
    height: int

    def __post_init__(self):
        K = np.asarray(self.K, dtype=np.float64)
        R = np.asarray(self.R, dtype=np.float64)
        t = np.asarray(self.t, dtype=np.float64).ravel()
        where = f"camera {self.name!r}"
        if K.shape != (3, 3) or R.shape != (3, 3) or t.shape != (3,):
            raise CalibrationError(f"{where}: K and R must be 3x3 and t of length 3")
        dist = as_distortion(self.dist)
        if not all(np.isfinite(a).all() for a in (K, R, t, dist)):
            raise CalibrationError(f"{where}: calibration holds NaN or infinite values")
        if (
            K[0, 0] <= 0
            or K[1, 1] <= 0
            or abs(K[2, 2] - 1) > 1e-9
            or np.any(K[[1, 2, 2], [0, 0, 1]])
        ):
            raise CalibrationError(
                f"{where}: K must be upper triangular with positive focal lengths"
            )
        with np.errstate(over="ignore", invalid="ignore"):  # huge entries: not orthonormal
            orthonormal = np.abs(R.T @ R - np.eye(3)).max() <= _ORTHO_TOL
        if not orthonormal or np.linalg.det(R) < 0:
            raise CalibrationError(
                f"{where}: rotation is not orthonormal (R^T R != I or det(R) < 0)"
            )
        if int(self.width) <= 0 or int(self.height) <= 0:
            raise CalibrationError(
                f"{where}: image size {self.width}x{self.height} is not positive"
            )
        _check_ranges(where, K, t, int(self.width), int(self.height))
        for key, value in (("K", K), ("R", R), ("t", t), ("dist", dist)):
            value.setflags(write=False)
            object.__setattr__(self, key, value)
        object.__setattr__(self, "width", int(self.width))
        object.__setattr__(self, "height", int(self.height))

    def __getstate__(self) -> dict:
        """Pickled without what it caches (pixel rays, undistortion maps): a copy sent to
        another process recomputes them there if it needs them."""
        return {f.name: self.__dict__[f.name] for f in fields(self)}

    # ------------------------------------------------------------------ geometry
    @property
    def centre(self) -> np.ndarray:
        """``(3,) float64`` optical centre in world coordinates, metres."""
        return -self.R.T @ self.t

    @property
    def viewing_direction(self) -> np.ndarray:
        """``(3,) float64`` unit optical axis (+Z of the camera) in world coordinates."""
        return self.R[2].copy()

    @property
    def focal(self) -> float:
        """Mean focal length ``(fx + fy) / 2``, pixels: metres at depth ``z`` per pixel are
        ``z / focal``."""
        return float(0.5 * (self.K[0, 0] + self.K[1, 1]))

    @property
    def projection_matrix(self) -> np.ndarray:
        """``(3, 4) float64`` ``K [R | t]`` (ignores distortion)."""
        return self.K @ np.hstack([self.R, self.t[:, None]])

    @property
    def is_distorted(self) -> bool:
        return bool(np.any(self.dist != 0))

    def to_camera(self, points: np.ndarray) -> np.ndarray:
        """World ``(N, 3)`` points to camera coordinates ``(N, 3) float64``."""
        # einsum, not @: OpenBLAS threads make this small matmul 10x slower on a busy machine.
        return np.einsum("ij,kj->ik", np.asarray(points, dtype=np.float64), self.R) + self.t

    def project(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Project world points into the image.

        Args:
            points: ``(N, 3)`` world points, metres.

        Returns:
            ``uv``: ``(N, 2) float64`` pixels, NaN where the point is behind the camera or so far
            outside the field of view that the distortion polynomial is no longer one-to-one;
            ``depth``: ``(N,) float64`` camera Z, metres.
        """
        pc = self.to_camera(points)
        return self.project_camera(pc), pc[:, 2]

    def project_camera(self, pc: np.ndarray) -> np.ndarray:
        """``(N, 2) float64`` pixels of camera-frame points ``pc`` ``(N, 3)`` (metres), NaN
        where :meth:`project` gives NaN."""
        depth = pc[:, 2]
        with np.errstate(divide="ignore", invalid="ignore"):
            xy = pc[:, :2] / depth[:, None]
        xy_d = self._distort(xy)
        valid = depth > 1e-9
        if self.is_distorted:  # without distortion the radius is unlimited
            valid &= np.einsum("ij,ij->i", xy, xy) <= self._max_radius2
        uv = np.einsum("ij,kj->ik", xy_d, self.K[:2, :2]) + self.K[:2, 2]
        uv[~valid] = np.nan
        return uv

    def in_image(self, uv: np.ndarray, margin: float = 0.0) -> np.ndarray:
        """``(N,) bool``: pixels inside the image, at least ``margin`` px from its border."""
        u, v = uv[:, 0], uv[:, 1]
        with np.errstate(invalid="ignore"):
            return (
                (u >= -0.5 + margin)
                & (u <= self.width - 0.5 - margin)
                & (v >= -0.5 + margin)
                & (v <= self.height - 0.5 - margin)
            )

    def normalized_from_pixels(self, uv: np.ndarray) -> np.ndarray:
        """Undistort pixels to normalised image coordinates ``(N, 2) float64`` (``x/z, y/z``)."""
        uv = np.asarray(uv, dtype=np.float64).reshape(-1, 1, 2)
        if not self.is_distorted:
            # K is upper triangular: back substitution (LAPACK's threads crawl on a busy machine).
            (fx, skew, cx), (_, fy, cy) = self.K[:2]
            y = (uv[:, 0, 1] - cy) / fy
            return np.stack([(uv[:, 0, 0] - cx - skew * y) / fx, y], axis=1)
        criteria = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 100, 1e-10)
        return cv2.undistortPoints(uv, self.K, self.dist, criteria=criteria).reshape(-1, 2)

    def pixel_rays(self, uv: np.ndarray) -> np.ndarray:
        """Unit viewing rays ``(N, 3) float64`` in world coordinates through pixels ``(N, 2)``."""
        xy = self.normalized_from_pixels(uv)
        d = np.einsum("ij,jk->ik", np.hstack([xy, np.ones((len(xy), 1))]), self.R)
        return d / np.linalg.norm(d, axis=1, keepdims=True)

    @cached_property
    def pixel_grid_rays(self) -> np.ndarray:
        """``(H * W, 3) float64`` unit world rays through every pixel centre, row by row.

        Computed once per camera (undistorting a whole image is the slow part of ray casting).
        """
        v, u = np.mgrid[0 : self.height, 0 : self.width]
        rays = self.pixel_rays(np.stack([u.ravel(), v.ravel()], axis=1).astype(np.float64))
        rays.setflags(write=False)
        return rays

    def backproject(self, uv: np.ndarray, depth: np.ndarray) -> np.ndarray:
        """World points ``(N, 3)`` at camera depth ``depth`` ``(N,)`` (metres) on pixels ``uv``."""
        xy = self.normalized_from_pixels(uv)
        pc = np.hstack([xy, np.ones((len(xy), 1))]) * np.asarray(depth, dtype=np.float64)[:, None]
        return (pc - self.t) @ self.R

    # ------------------------------------------------------------------ images
    def undistorted(self) -> Camera:
        """The same camera without lens distortion (same ``K``), for undistorted images."""
        return replace(self, dist=np.zeros(N_DIST))

    def undistort_image(self, image: np.ndarray, interpolation: int = cv2.INTER_LINEAR):
        """Resample an image of this camera to :meth:`undistorted` (``(H, W[, C])``, any dtype)."""
        if not self.is_distorted:
            return image
        map_x, map_y = self._undistort_maps
        return cv2.remap(image, map_x, map_y, interpolation, borderMode=cv2.BORDER_CONSTANT)

    # ------------------------------------------------------------------ internals
    @cached_property
    def _undistort_maps(self) -> tuple[np.ndarray, np.ndarray]:
        size = (self.width, self.height)
        return cv2.initUndistortRectifyMap(self.K, self.dist, None, self.K, size, cv2.CV_32FC1)

    def _distort(self, xy: np.ndarray) -> np.ndarray:
        if not self.is_distorted:
            return xy
        k1, k2, p1, p2, k3, k4, k5, k6 = self.dist
        x, y = xy[:, 0], xy[:, 1]
        r2 = x * x + y * y
        radial = (1 + r2 * (k1 + r2 * (k2 + r2 * k3))) / (1 + r2 * (k4 + r2 * (k5 + r2 * k6)))
        xd = x * radial + 2 * p1 * x * y + p2 * (r2 + 2 * x * x)
        yd = y * radial + p1 * (r2 + 2 * y * y) + 2 * p2 * x * y
        return np.stack([xd, yd], axis=1)

    @cached_property
    def _max_radius2(self) -> float:
        """Squared normalised radius beyond which :meth:`project` gives NaN.

        Strong barrel distortion folds back on itself outside the image, so far-away points
        would land in the image by mistake. The limit is 1.5x the radius of the image corners,
        or the first radius where the distorted radius stops growing if that is smaller.
        """
        if not self.is_distorted:
            return np.inf
        w, h = self.width - 0.5, self.height - 0.5
        corners = np.array([[-0.5, -0.5], [w, -0.5], [-0.5, h], [w, h]])
        limit = 1.5 * np.linalg.norm(self.normalized_from_pixels(corners), axis=1).max()
        radii = np.linspace(0.0, limit, 2001)[1:]
        for angle in np.linspace(0.0, np.pi, 8, endpoint=False):
            direction = np.array([np.cos(angle), np.sin(angle)])
            rd = np.linalg.norm(self._distort(radii[:, None] * direction), axis=1)
            folds = np.flatnonzero(np.diff(rd) <= 0)
            if folds.size:
                limit = min(limit, radii[folds[0]])
        return float(limit**2)
