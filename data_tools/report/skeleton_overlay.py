"""The tracked skeleton drawn over the input images of several cameras (the paper's Figs. 9-10),
with the true skeleton and other trackers' skeletons where the report has them."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from matplotlib import patheffects
from matplotlib.lines import Line2D

from data_tools.report.style import new_figure, save
from recon.camera import Camera


@dataclass(frozen=True)
class Skeleton2D:
    """One skeleton to draw: ``positions`` ``(J, 3)`` metres, ``parents`` ``(J,)`` (-1 root),
    its legend ``label`` and ``short`` name, line ``colour``, ``width`` (points), whether
    ``dashed`` (so that a line under it still shows), and whether it is the ``truth`` the
    others are measured from."""

    label: str
    short: str
    positions: np.ndarray
    parents: list[int]
    colour: str
    width: float = 2.5
    dashed: bool = False
    truth: bool = False


def pick_cameras(cameras: list[Camera], count: int) -> list[Camera]:
    """``count`` cameras spread evenly over the capture's order (rings are listed around)."""
    if len(cameras) <= count:
        return list(cameras)
    picks = np.linspace(0, len(cameras), count, endpoint=False).astype(int)
    return [cameras[i] for i in picks]


def crop_box(
    camera: Camera, points: np.ndarray, mask: np.ndarray | None, margin: float = 0.15
) -> tuple[int, int, int, int]:
    """``(u0, u1, v0, v1)`` pixels around the projected ``points`` ``(N, 3)`` and the mask's
    foreground, widened by ``margin`` of their size and kept inside the image."""
    uv, _ = camera.project(points)
    uv = uv[np.isfinite(uv).all(axis=1)]
    if mask is not None and mask.any():
        rows, cols = np.nonzero(mask)
        uv = np.vstack([uv, [[cols.min(), rows.min()], [cols.max(), rows.max()]]])
    if len(uv) == 0:
        return 0, camera.width, 0, camera.height
    lo, hi = uv.min(axis=0), uv.max(axis=0)
    pad = margin * max(hi - lo) + 10
    u0, v0 = np.maximum(np.floor(lo - pad), 0).astype(int)
    u1 = int(min(np.ceil(hi[0] + pad), camera.width))
    v1 = int(min(np.ceil(hi[1] + pad), camera.height))
    return u0, u1, v0, v1


def draw_skeleton(ax, camera: Camera, skeleton: Skeleton2D) -> None:
    """Bones as lines, joints as dots, with a thin dark outline so that they read on any
    texture."""
    uv, _ = camera.project(skeleton.positions)
    outline = [patheffects.withStroke(linewidth=skeleton.width + 1.5, foreground="black")]
    for child, parent in enumerate(skeleton.parents):
        if parent >= 0 and np.isfinite(uv[[child, parent]]).all():
            ax.plot(
                uv[[parent, child], 0],
                uv[[parent, child], 1],
                color=skeleton.colour,
                linewidth=skeleton.width,
                linestyle=(0, (3, 2)) if skeleton.dashed else "-",
                solid_capstyle="round",
                path_effects=outline,
            )
    ax.plot(
        uv[:, 0],
        uv[:, 1],
        "o",
        color=skeleton.colour,
        markersize=skeleton.width + 2,
        markeredgecolor="black",
        linestyle="none",
    )


def pixel_offset(camera: Camera, skeleton: Skeleton2D, truth: Skeleton2D) -> float:
    """The largest image distance (pixels) between a joint of ``skeleton`` and the truth's."""
    uv, _ = camera.project(skeleton.positions)
    true_uv, _ = camera.project(truth.positions)
    return float(np.nanmax(np.linalg.norm(uv - true_uv, axis=1)))


def skeleton_figure(
    images: list[tuple[Camera, np.ndarray, np.ndarray | None]],
    skeletons: list[Skeleton2D],
    title: str,
    folder: Path,
    name: str,
) -> str:
    """A grid of the cameras' images (``(camera, RGB image, mask or None)``), each cropped to
    the subject, with every skeleton drawn over it in order; one legend for all. With a truth
    skeleton, each panel gives how far (pixels) the others' joints are from it."""
    columns = min(len(images), 2)
    rows = int(np.ceil(len(images) / columns))
    fig = new_figure(5.2 * columns, 3.9 * rows + 0.8)
    axes = fig.subplots(rows, columns, squeeze=False).ravel()
    points = np.vstack([s.positions for s in skeletons])
    for ax, (camera, image, mask) in zip(axes, images):
        u0, u1, v0, v1 = crop_box(camera, points, mask)
        ax.imshow(image, extent=(-0.5, camera.width - 0.5, camera.height - 0.5, -0.5))
        for skeleton in skeletons:
            draw_skeleton(ax, camera, skeleton)
        ax.set_xlim(u0 - 0.5, u1 - 0.5)
        ax.set_ylim(v1 - 0.5, v0 - 0.5)
        ax.set_title(_panel_title(camera, skeletons), fontsize=10)
        ax.set_xticks([])
        ax.set_yticks([])
    for ax in axes[len(images) :]:
        ax.set_axis_off()
    handles = [
        Line2D(
            [],
            [],
            color=s.colour,
            linewidth=s.width,
            linestyle=(0, (3, 2)) if s.dashed else "-",
            marker="o",
            markeredgecolor="black",
        )
        for s in skeletons
    ]
    fig.legend(
        handles,
        [s.label for s in skeletons],
        loc="outside lower center",
        ncols=len(handles),
        fontsize=9,
        facecolor="#bbbbbb",
    )
    fig.suptitle(title, fontsize=11)
    return save(fig, folder, name)


def _panel_title(camera: Camera, skeletons: list[Skeleton2D]) -> str:
    truth = next((s for s in skeletons if s.truth), None)
    others = [s for s in skeletons if not s.truth]
    if truth is None or not others:
        return camera.name
    offsets = ", ".join(f"{s.short} {pixel_offset(camera, s, truth):.1f}" for s in others)
    return f"{camera.name}\nworst joint, pixels from the truth: {offsets}"
