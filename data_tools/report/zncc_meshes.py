"""Meshes ray cast from two sides and coloured per vertex, as in the paper's Fig. 6b: ZNCC (blue
consistent, red not, grey where fewer than two cameras see the vertex) and, with ground truth,
the distance to the true surface."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import open3d as o3d
from matplotlib import colormaps
from matplotlib.cm import ScalarMappable
from matplotlib.colors import Normalize
from matplotlib.patches import Patch

from data_tools.evaluation.measures import views_of
from data_tools.report.options import RenderOptions
from data_tools.report.style import new_figure, save
from recon.camera import Camera
from recon.mesh import Mesh
from recon.metrics import raycasting_scene

UNSEEN = np.array([0.62, 0.62, 0.62])
ZNCC_CMAP = "RdYlBu"
ERROR_CMAP = "YlOrRd"


@dataclass(frozen=True)
class View:
    """A virtual camera looking at the mesh's centre from ``direction`` (unit, world); ``name``
    says where it is, e.g. "above cam00's side"."""

    name: str
    direction: np.ndarray


def broadside(points: np.ndarray) -> np.ndarray:
    """``(3,)`` unit axis along which ``points`` ``(N, 3)`` are thinnest (the normal of their
    best-fitting plane): looking along it shows the most of a flat-ish subject."""
    _, _, axes = np.linalg.svd(points - points.mean(axis=0), full_matrices=False)
    return axes[-1]


def opposite_views(
    cameras: list[Camera], target: np.ndarray, up: np.ndarray, elevation: float, facing: np.ndarray
) -> list[View]:
    """Two views that together show most of the surface: from above the side of the camera
    that looks most nearly along ``facing`` (seen from above), and from below the side of the
    camera most opposite to it, ``elevation`` degrees off the plane normal to ``up``."""
    directions = np.array([cam.centre - target for cam in cameras])
    flat = directions - np.outer(directions @ up, up)
    flat /= np.maximum(np.linalg.norm(flat, axis=1, keepdims=True), 1e-12)
    first = int(np.argmax(np.abs(flat @ facing)))
    other = int(np.argmin(flat @ flat[first]))
    tilt = np.deg2rad(elevation)
    return [
        View(f"above {cameras[first].name}'s side", np.cos(tilt) * flat[first] + np.sin(tilt) * up),
        View(f"below {cameras[other].name}'s side", np.cos(tilt) * flat[other] - np.sin(tilt) * up),
    ]


def render(
    mesh: Mesh, colours: np.ndarray, view: View, up: np.ndarray, options: RenderOptions
) -> np.ndarray:
    """``(H, W, 3) float64`` image in [0, 1]: ``mesh`` with per-vertex ``colours`` ``(N, 3)``
    interpolated over each triangle and Lambert-shaded from the eye; white background."""
    lo, hi = mesh.vertices.min(axis=0), mesh.vertices.max(axis=0)
    target, radius = (lo + hi) / 2, np.linalg.norm(hi - lo) / 2
    distance = 1.05 * radius / np.sin(np.deg2rad(options.fov) / 2)
    eye = target + distance * view.direction
    if abs(float(np.dot(up, view.direction))) > 0.99:  # looking straight down: any up will do
        up = np.roll(up, 1)
    width, height = options.size
    rays = o3d.t.geometry.RaycastingScene.create_rays_pinhole(
        fov_deg=options.fov,
        center=target.tolist(),
        eye=eye.tolist(),
        up=up.tolist(),
        width_px=width,
        height_px=height,
    )
    hits = raycasting_scene(mesh).cast_rays(rays)
    hit = np.isfinite(hits["t_hit"].numpy())
    face = hits["primitive_ids"].numpy()[hit].astype(np.int64)
    uv = hits["primitive_uvs"].numpy()[hit]
    corners = colours[mesh.faces[face]]
    colour = (1 - uv.sum(axis=1))[:, None] * corners[:, 0]
    colour += uv[:, :1] * corners[:, 1] + uv[:, 1:] * corners[:, 2]
    directions = rays.numpy()[..., 3:][hit]
    directions /= np.linalg.norm(directions, axis=1, keepdims=True)
    slope = np.abs(np.einsum("ij,ij->i", hits["primitive_normals"].numpy()[hit], directions))
    image = np.ones((height, width, 3))
    image[hit] = colour * (options.ambient + (1 - options.ambient) * slope)[:, None]
    return np.clip(image[_crop(hit)], 0, 1)


def _crop(hit: np.ndarray, margin: float = 0.04) -> tuple[slice, slice]:
    """The rows and columns around the ``True`` pixels of ``hit`` ``(H, W)``, plus a margin."""
    if not hit.any():
        return slice(None), slice(None)
    rows, cols = np.flatnonzero(hit.any(axis=1)), np.flatnonzero(hit.any(axis=0))
    pad = int(margin * max(hit.shape))
    return (
        slice(max(rows[0] - pad, 0), rows[-1] + pad + 1),
        slice(max(cols[0] - pad, 0), cols[-1] + pad + 1),
    )


def zncc_colours(zncc: np.ndarray, n_views: np.ndarray) -> np.ndarray:
    """``(N, 3)`` RGB: ZNCC -1..1 on red-yellow-blue, grey where ``n_views < 2``."""
    colours = colormaps[ZNCC_CMAP](Normalize(-1, 1)(zncc))[:, :3]
    colours[n_views < 2] = UNSEEN
    return colours


def error_colours(distances: np.ndarray, vmax: float) -> np.ndarray:
    """``(N, 3)`` RGB: distance to the true surface 0..``vmax`` (metres) on yellow-red."""
    return colormaps[ERROR_CMAP](Normalize(0, vmax)(distances))[:, :3]


def mesh_figure(
    mesh: Mesh,
    views: list[View],
    up: np.ndarray,
    title: str,
    folder: Path,
    name: str,
    distances: np.ndarray | None = None,
    vmax: float = 0.04,
    options: RenderOptions | None = None,
) -> str:
    """One frame: ZNCC from each view and, given ``distances`` ``(N,)`` (metres) to the true
    surface, the error from the first view beside them, on a scale that saturates at ``vmax``
    metres."""
    options = options or RenderOptions()
    zncc = mesh.attributes["zncc"].astype(np.float64)
    n_views = views_of(mesh)
    panels = [
        (render(mesh, zncc_colours(zncc, n_views), view, up, options), f"ZNCC, {view.name}")
        for view in views
    ]
    if distances is not None:
        colours = error_colours(distances, vmax)
        panels.append((render(mesh, colours, views[0], up, options), f"error, {views[0].name}"))
    fig = new_figure(3.3 * len(panels) + 1.4, 4.3)
    axes = fig.subplots(1, len(panels), squeeze=False)[0]
    for ax, (image, label) in zip(axes, panels):
        ax.imshow(image)
        ax.set_title(label, fontsize=10)
        ax.set_axis_off()
    zncc_bar = fig.colorbar(
        ScalarMappable(Normalize(-1, 1), ZNCC_CMAP), ax=list(axes[: len(views)]), shrink=0.75
    )
    zncc_bar.set_label("ZNCC (mean over camera pairs)")
    fig.legend(
        handles=[Patch(color=UNSEEN, label="grey: seen by fewer than 2 cameras (no ZNCC)")],
        loc="outside lower left",
        fontsize=9,
        frameon=False,
    )
    if distances is not None:
        error_bar = fig.colorbar(
            ScalarMappable(Normalize(0, 100 * vmax), ERROR_CMAP),
            ax=axes[-1],
            shrink=0.75,
            extend="max",
        )
        error_bar.set_label("distance to the true surface (cm)")
    fig.suptitle(title, fontsize=11)
    return save(fig, folder, name)
