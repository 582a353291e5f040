"""Silhouettes as signed pixel-distance maps, and bounds of the silhouette field over cells.

For a camera ``c`` with mask ``M_c``, the *silhouette field* of a world point ``X`` that projects
to pixel ``u`` at depth ``z`` is

    phi_c(X) = sdf_c(u) * z / f_c          (metres, positive inside the silhouette)

where ``sdf_c`` is the signed distance (pixels) from ``u`` to the silhouette's boundary, sampled
bilinearly, and ``f_c`` the mean focal length: the pixel distance converted to metres at the
point's depth. A point that does not project into the image (outside it, behind the camera, or
beyond the range where the lens model is valid) is not constrained by ``c``: ``phi_c = +inf``.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from recon.camera import Camera
from recon.errors import ReconError

SQRT2 = float(np.sqrt(2.0))
# Pixels of slack on every cell bound: half a pixel at the image border, and float32 rounding.
_CELL_SLACK_PX = 0.6


@dataclass(frozen=True, eq=False)
class Silhouette:
    """One camera's mask, ready for projection tests.

    Attributes:
        camera: the camera.
        sdf: ``(H, W) float32`` signed distance (pixels) from each pixel centre to the boundary
            between foreground and background pixels, positive in the foreground. The outside
            of the image counts as foreground: a camera does not carve what it does not see.
            Bilinear interpolation of this map is sqrt(2)-Lipschitz.
        focal: mean focal length, pixels (converts pixel distances to metres).
        gain: upper bound of the projection's pixels per unit of normalised image coordinate
            (the spectral norm of its Jacobian, lens distortion included) near the image.
        image_radius: largest normalised (undistorted) radius of the image's corners.
    """

    camera: Camera
    sdf: np.ndarray
    focal: float
    gain: float
    image_radius: float


@dataclass(frozen=True, eq=False)
class FieldBounds:
    """Bounds of one camera's silhouette field ``phi_c`` over each of ``N`` cells.

    Attributes:
        lower: ``(N,) float64`` metres, ``phi_c >= lower`` at every point of the cell
            (``+inf`` where the camera sees no point of it).
        upper: ``(N,) float64`` metres, ``phi_c <= upper`` at every point (``+inf`` unless the
            camera sees the whole cell).
        seen: ``(N,) bool``, every point of the cell projects into the image.
        maybe_seen: ``(N,) bool``, some point of the cell may project into the image.
    """

    lower: np.ndarray
    upper: np.ndarray
    seen: np.ndarray
    maybe_seen: np.ndarray


def silhouette(camera: Camera, mask: np.ndarray) -> Silhouette:
    """Prepare ``mask`` (``(H, W) bool``, the camera's image size) of ``camera``."""
    mask = np.asarray(mask)
    if mask.shape != (camera.height, camera.width):
        raise ReconError(
            f"mask of camera {camera.name!r} is {mask.shape[1]}x{mask.shape[0]} but the camera "
            f"is {camera.width}x{camera.height}"
        )
    sdf = signed_distance_map(mask.astype(bool))
    radius = _image_radius(camera)
    return Silhouette(camera, sdf, camera.focal, _pixel_gain(camera, radius), radius)


def signed_distance_map(mask: np.ndarray) -> np.ndarray:
    """``(H, W) float32``: signed pixel distance to the mask's boundary, positive inside.

    A foreground pixel next to a background one gets +0.5, the background pixel -0.5, so the
    bilinear zero crossing lies on the edge between them. Pixels outside the image count as
    foreground. Distances are OpenCV's 5x5 chamfer estimate of the Euclidean one (within about
    2%, five times faster than the exact transform); neighbours along a row or column still
    differ by at most 1, which is all the cell bounds rely on.
    """
    h, w = mask.shape
    limit = np.float32(h + w)
    to_background = cv2.distanceTransform(mask.astype(np.uint8), cv2.DIST_L2, cv2.DIST_MASK_5)
    to_foreground = cv2.distanceTransform((~mask).astype(np.uint8), cv2.DIST_L2, cv2.DIST_MASK_5)
    rows, cols = np.arange(h, dtype=np.float32), np.arange(w, dtype=np.float32)
    to_border = np.minimum(
        np.minimum(rows + 1, h - rows)[:, None], np.minimum(cols + 1, w - cols)[None, :]
    )
    inside = np.minimum(to_background, limit) - 0.5
    outside = np.minimum(to_foreground, to_border) - 0.5
    return np.where(mask, inside, -outside).astype(np.float32)


def field_at(sil: Silhouette, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The exact field at ``points`` ``(N, 3)``.

    Returns ``phi_c`` ``(N,) float64`` metres (``+inf`` where not seen) and ``seen`` ``(N,)
    bool``, whether each point projects into the image.
    """
    cam = sil.camera
    uv, depth = cam.project(points)
    rect = _rect_distance(uv, cam.width, cam.height)
    with np.errstate(invalid="ignore"):
        seen = rect >= 0
    phi = np.where(seen, _sample(sil.sdf, uv, rect) * depth / sil.focal, np.inf)
    return phi, seen


def field_bounds(sil: Silhouette, centres: np.ndarray, radius: float) -> FieldBounds:
    """Bound ``phi_c`` over balls of ``radius`` metres around ``centres`` ``(N, 3)``.

    The ball projects within ``r = gain * radius * D / (z (z - radius))`` pixels of its centre's
    projection (``z`` the centre's depth, ``D`` its distance to the camera), and the sampled
    ``sdf`` changes by at most ``sqrt(2) r`` over that disc.
    """
    cam = sil.camera
    uv, depth = cam.project(centres)
    offset = centres - cam.centre
    distance = np.sqrt(np.einsum("ij,ij->i", offset, offset))
    near, far = depth - radius, depth + radius
    projected = np.isfinite(uv[:, 0])
    valid = projected & (near > 0)
    with np.errstate(divide="ignore", invalid="ignore"):
        spread = radius * distance / (depth * near)  # ball radius, normalised coordinates
        r = np.where(valid, sil.gain * spread, np.inf)
        rect = _rect_distance(uv, cam.width, cam.height)
        seen = valid & (rect >= r)
        maybe_seen = (valid & (rect > -r)) | ((near <= 0) & (far > 0))
    lost = ~projected & (near > 0)  # in front, but beyond the range of the lens model
    if lost.any():
        pc = cam.to_camera(centres[lost])
        off_axis = np.hypot(pc[:, 0], pc[:, 1]) / pc[:, 2]
        maybe_seen[lost] = off_axis - spread[lost] < sil.image_radius
    with np.errstate(invalid="ignore"):
        reach = SQRT2 * r + _CELL_SLACK_PX
        s = _sample(sil.sdf, uv, rect)
        lo_px, hi_px = s - reach, s + reach
        lower = np.where(lo_px >= 0, lo_px * near, lo_px * far) / sil.focal
        upper = np.where(hi_px >= 0, hi_px * far, hi_px * near) / sil.focal
    lower = np.where(maybe_seen, np.where(valid, lower, -np.inf), np.inf)
    upper = np.where(seen, upper, np.inf)
    return FieldBounds(lower, upper, seen, maybe_seen)


def sample_sdf(sil: Silhouette, uv: np.ndarray) -> np.ndarray:
    """``(N,) float64`` bilinear ``sdf`` at pixels ``uv`` ``(N, 2)``.

    Outside the image it returns the distance to the image's rectangle, a lower bound of the
    distance to any background pixel; NaN stays NaN.
    """
    return _sample(sil.sdf, uv, _rect_distance(uv, sil.camera.width, sil.camera.height))


def _sample(sdf: np.ndarray, uv: np.ndarray, rect: np.ndarray) -> np.ndarray:
    h, w = sdf.shape
    x = np.clip(uv[:, 0], 0, w - 1)
    y = np.clip(uv[:, 1], 0, h - 1)
    finite = np.isfinite(x) & np.isfinite(y)
    x0 = np.clip(np.where(finite, x, 0).astype(np.int64), 0, max(w - 2, 0))
    y0 = np.clip(np.where(finite, y, 0).astype(np.int64), 0, max(h - 2, 0))
    fx, fy = x - x0, y - y0
    x1, y1 = np.minimum(x0 + 1, w - 1), np.minimum(y0 + 1, h - 1)
    top = sdf[y0, x0] * (1 - fx) + sdf[y0, x1] * fx
    bottom = sdf[y1, x0] * (1 - fx) + sdf[y1, x1] * fx
    value = top * (1 - fy) + bottom * fy
    with np.errstate(invalid="ignore"):
        return np.where(rect < 0, -rect, value)


def _rect_distance(uv: np.ndarray, width: int, height: int) -> np.ndarray:
    """``(N,)`` signed distance (pixels) from ``uv`` to the image's edge, positive inside."""
    qx = np.abs(uv[:, 0] - 0.5 * (width - 1)) - 0.5 * width
    qy = np.abs(uv[:, 1] - 0.5 * (height - 1)) - 0.5 * height
    outside = np.hypot(np.maximum(qx, 0), np.maximum(qy, 0))
    return -(outside + np.minimum(np.maximum(qx, qy), 0))


def _pixel_gain(camera: Camera, image_radius: float) -> float:
    """Largest spectral norm of d(pixel)/d(normalised coordinate) on and around the image.

    Without distortion that is the norm of the 2x2 intrinsic block; with distortion it is
    found numerically on a grid over 1.5x the image's normalised radius.
    """
    block = camera.K[:2, :2]
    if not camera.is_distorted:
        return float(np.linalg.norm(block, 2))
    steps = np.linspace(-1.5 * image_radius, 1.5 * image_radius, 121)
    step = steps[1] - steps[0]
    xy = np.stack(np.meshgrid(steps, steps), axis=-1).reshape(-1, 2)
    jac = np.stack([_project_normalized(camera, xy + d) for d in ([step, 0], [0, step])], axis=2)
    jac = (jac - _project_normalized(camera, xy)[:, :, None]) / step
    jac = jac[np.isfinite(jac).all(axis=(1, 2))]
    norms = np.linalg.norm(jac, ord=2, axis=(1, 2))
    return float(max(norms.max(initial=0.0), np.linalg.norm(block, 2)))


def _image_radius(camera: Camera) -> float:
    w, h = camera.width - 0.5, camera.height - 0.5
    corners = np.array([[-0.5, -0.5], [w, -0.5], [-0.5, h], [w, h]])
    return float(np.linalg.norm(camera.normalized_from_pixels(corners), axis=1).max())


def _project_normalized(camera: Camera, xy: np.ndarray) -> np.ndarray:
    """Pixels ``(N, 2)`` of normalised image coordinates ``xy`` (NaN where invalid)."""
    points_cam = np.hstack([xy, np.ones((len(xy), 1))])
    return camera.project((points_cam - camera.t) @ camera.R)[0]
