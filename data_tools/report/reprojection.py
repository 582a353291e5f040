"""Calibration check: the reconstruction ray cast into each camera (lens distortion included)
and laid over its image and mask, with the silhouette IoU of every camera."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
from matplotlib.patches import Patch

from data_tools.report.style import new_figure, save
from recon.camera import Camera
from recon.mesh import Mesh
from recon.metrics import raycasting_scene, render_silhouette

EXTRA = np.array([1.0, 0.15, 0.1])  # mesh where the mask is background
MISSING = np.array([0.1, 0.45, 1.0])  # mask foreground the mesh does not cover
OUTLINE = np.array([1.0, 0.9, 0.0])
_KERNEL = np.ones((3, 3), np.uint8)


def silhouettes(mesh: Mesh, cameras: list[Camera]) -> list[np.ndarray]:
    """``(H, W) bool`` per camera: the pixels the mesh covers."""
    scene = raycasting_scene(mesh)
    return [render_silhouette(scene, cam) for cam in cameras]


def iou(rendered: np.ndarray, mask: np.ndarray) -> float:
    """Intersection over union of two ``(H, W) bool`` silhouettes (1 when both are empty)."""
    union = np.count_nonzero(rendered | mask)
    return np.count_nonzero(rendered & mask) / union if union else 1.0


def overlay(image: np.ndarray, rendered: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """``(H, W, 3) float64``: the image dimmed, red where the mesh covers background, blue
    where it misses foreground, and the mesh's outline in yellow."""
    out = 0.75 * image.astype(np.float64) / 255
    for where, colour in ((rendered & ~mask, EXTRA), (mask & ~rendered, MISSING)):
        out[where] = 0.35 * out[where] + 0.65 * colour
    edge = cv2.morphologyEx(rendered.astype(np.uint8), cv2.MORPH_GRADIENT, _KERNEL) > 0
    out[edge] = OUTLINE
    return out


def overlay_figure(
    views: list[tuple[Camera, np.ndarray, np.ndarray, np.ndarray]],
    title: str,
    folder: Path,
    name: str,
) -> str:
    """Grid of ``(camera, image, mask, rendered)`` overlays, each titled with its IoU."""
    columns = min(len(views), 3)
    rows = int(np.ceil(len(views) / columns))
    width = 4.0 * columns
    aspect = views[0][1].shape[0] / views[0][1].shape[1]
    fig = new_figure(width, rows * (width / columns) * aspect + 1.2)
    axes = fig.subplots(rows, columns, squeeze=False).ravel()
    for ax, (camera, image, mask, rendered) in zip(axes, views):
        ax.imshow(overlay(image, rendered, mask))
        ax.set_title(f"{camera.name}: IoU {iou(rendered, mask):.3f}", fontsize=10)
        ax.set_xticks([])
        ax.set_yticks([])
    for ax in axes[len(views) :]:
        ax.set_axis_off()
    handles = [
        Patch(color=OUTLINE, label="outline of the re-projected mesh"),
        Patch(color=EXTRA, label="mesh over background"),
        Patch(color=MISSING, label="foreground the mesh misses"),
    ]
    fig.legend(handles=handles, loc="outside lower center", ncols=3, fontsize=9)
    fig.suptitle(title, fontsize=11)
    return save(fig, folder, name)


def mismatch_figure(names: list[str], ious: np.ndarray, frame: str, folder: Path) -> str:
    """Bar chart of the silhouette mismatch ``1 - IoU`` (%) per camera, from zero; a badly
    calibrated camera stands out as a tall bar."""
    mismatch = 100 * (1 - np.asarray(ious))
    fig = new_figure(max(5.0, 0.45 * len(names) + 1.5), 3.4)
    ax = fig.add_subplot()
    order = np.arange(len(names))
    ax.bar(order, mismatch, color="#4c72b0")
    ax.axhline(np.median(mismatch), color="#555555", linestyle=":", label="median")
    ax.set_xticks(order, names, rotation=60, ha="right", fontsize=8)
    ax.set_ylim(0, max(1.0, 1.15 * float(mismatch.max())))
    ax.set_ylabel("1 − IoU (%)")
    ax.set_title(
        f"Silhouette mismatch per camera, frame {frame}: pixels in only one of mesh and mask, "
        "over their union",
        fontsize=10,
    )
    ax.grid(axis="y", alpha=0.3)
    ax.legend(loc="upper right", fontsize=9)
    return save(fig, folder, f"mismatch_{frame}.png")
