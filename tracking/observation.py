"""One frame's observed surface: the reconstructed mesh's vertices, normals and ZNCC."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tracking.errors import TrackingError


@dataclass(frozen=True, eq=False)
class Observation:
    """The vertices of a reconstructed mesh M_t.

    Attributes:
        points: ``(M, 3) float64`` vertex positions, metres.
        normals: ``(M, 3) float64`` unit normals, or ``None`` (point-to-plane needs them).
        zncc: ``(M,) float64`` photo-consistency in [-1, 1] (-1: seen by fewer than two
            cameras), or ``None`` (rho_p needs it).
    """

    points: np.ndarray
    normals: np.ndarray | None = None
    zncc: np.ndarray | None = None

    def __post_init__(self):
        points = np.asarray(self.points, dtype=np.float64)
        if points.ndim != 2 or points.shape[1] != 3 or len(points) == 0:
            raise TrackingError("the observed mesh has no vertices")
        if not np.isfinite(points).all():
            raise TrackingError("the observed mesh has NaN or infinite vertex positions")
        object.__setattr__(self, "points", points)
        if self.normals is not None:
            normals = np.asarray(self.normals, dtype=np.float64)
            if normals.shape != points.shape or not np.isfinite(normals).all():
                raise TrackingError("the observed mesh needs one finite normal per vertex")
            object.__setattr__(self, "normals", normals)
        if self.zncc is not None:
            zncc = np.asarray(self.zncc, dtype=np.float64).ravel()
            if zncc.shape != (len(points),) or not np.isfinite(zncc).all():
                raise TrackingError("the observed mesh needs one finite zncc value per vertex")
            object.__setattr__(self, "zncc", zncc)


def fitted_normals(points: np.ndarray, normals: np.ndarray, radius: float) -> np.ndarray:
    """Normals of planes fitted to each point's neighbours within ``radius`` (metres).

    A reconstructed mesh's own vertex normals follow its noise: with noise comparable to the
    edge length they point anywhere, and point-to-plane residuals along them pull the fit
    off (2 cm joint errors under 1 cm noise on paper-cg). A plane fitted over a few edges
    averages the noise out. Each fitted normal is oriented like the mesh's own.

    Args:
        points: ``(M, 3) float64`` positions, metres; ``normals``: ``(M, 3)`` the mesh's.
    Returns:
        ``(M, 3) float64`` unit normals.
    """
    import open3d as o3d  # here, not at import: Open3D takes a second to load

    cloud = o3d.t.geometry.PointCloud(o3d.core.Tensor(points))
    cloud.estimate_normals(max_nn=64, radius=radius)
    fitted = cloud.point.normals.numpy().astype(np.float64)
    flip = np.einsum("ij,ij->i", fitted, normals) < 0
    fitted[flip] *= -1
    return fitted
