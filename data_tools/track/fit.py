"""Whether skeleton.json describes the subject of the first mesh, checked before tracking.

A skeleton in other units than it says, or in another world frame, is no start for the
tracker: it would fit nothing and report every frame ``ok`` with the joints far from the body.
Two measures of the first frame, each with a margin far from what real captures give (the
synthetic scenes: spans 0.91-0.94 of the mesh's, 62-100 % of the joints inside the mesh at a
3 cm voxel, the rest within 20 cm of it):

* scale: the span (bounding-box diagonal) of the joints against the mesh's, in
  ``SPAN_RATIO``; a skeleton whose units are off by 10x or more falls outside. The mesh's span
  is its connected part nearest the joints' centre: a hull of four cameras has phantom parts as
  large as the body around it (a CMU window through four cameras: five parts of 1.5-1.8 m, the
  whole 7.1 m);
* place: at least ``MIN_SHARE`` of the joints inside the mesh or within ``NEAR`` of its span
  from its surface (thin limbs may be missing from a hull).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import open3d as o3d

from data_tools.errors import CaptureError
from data_tools.track.observations import connected_parts
from recon.mesh import Mesh
from tracking.skeleton import Skeleton

SPAN_RATIO = (0.25, 2.5)
MIN_SHARE = 0.5
NEAR = 0.1


def check_fit(skeleton: Skeleton, mesh: Mesh, path: Path) -> None:
    """Refuse, in one line, a ``skeleton`` (metres) that does not fit the first frame's
    ``mesh`` read from ``path``."""
    joints = np.asarray(skeleton.positions, dtype=np.float64)
    span = _span(joints)
    mesh_span = _span(_nearest_part(mesh, joints.mean(axis=0)))
    if not SPAN_RATIO[0] * mesh_span <= span <= SPAN_RATIO[1] * mesh_span:
        raise CaptureError(
            f"skeleton.json does not fit the first mesh {path}: its joints span {span:.3g} m, "
            f'the mesh {mesh_span:.3g} m; check skeleton.json\'s "units" (m, cm or mm)'
        )
    near = NEAR * mesh_span
    fits = _inside_or_near(mesh, joints, near)
    if fits.mean() < MIN_SHARE:
        centre = np.round(joints.mean(axis=0), 2).tolist()
        mesh_centre = np.round(mesh.vertices.mean(axis=0), 2).tolist()
        raise CaptureError(
            f"skeleton.json does not fit the first mesh {path}: {int(fits.sum())} of "
            f"{len(joints)} joints lie inside it or within {near:.2f} m of it, at least "
            f"{MIN_SHARE:.0%} must (joints around {centre}, mesh around {mesh_centre}: is the "
            "skeleton in the calibration's world frame?)"
        )


def _nearest_part(mesh: Mesh, point: np.ndarray) -> np.ndarray:
    """The vertices of ``mesh``'s connected part (through its faces) nearest ``point (3,)``."""
    labels = connected_parts(mesh)
    nearest = int(np.argmin(np.linalg.norm(mesh.vertices - point, axis=1)))
    return mesh.vertices[labels == labels[nearest]]


def _span(points: np.ndarray) -> float:
    return float(np.linalg.norm(points.max(axis=0) - points.min(axis=0)))


def _inside_or_near(mesh: Mesh, points: np.ndarray, near: float) -> np.ndarray:
    """``(N,) bool``: each point inside the closed ``mesh`` or within ``near`` metres of it."""
    scene = o3d.t.geometry.RaycastingScene()
    scene.add_triangles(
        o3d.core.Tensor(mesh.vertices.astype(np.float32)),
        o3d.core.Tensor(mesh.faces.astype(np.uint32)),
    )
    query = o3d.core.Tensor(points.astype(np.float32))
    inside = scene.compute_occupancy(query).numpy() > 0
    return inside | (scene.compute_distance(query).numpy() <= near)
