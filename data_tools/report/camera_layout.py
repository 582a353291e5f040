"""The rig seen from above and from the side: camera centres, viewing directions, the subject."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from data_tools.report.style import new_figure, save
from recon.camera import Camera

AXES = "xyz"


def scene_up(cameras: list[Camera]) -> np.ndarray:
    """``(3,)`` unit world "up": the normal of the plane that fits the camera centres best
    (rigs are rings around the subject), on the side of the cameras' mean up axis (-Y); that
    mean axis itself when the centres do not span a plane (fewer than three, or in a line)."""
    mean_up = -np.mean([cam.R[1] for cam in cameras], axis=0)
    mean_up /= np.linalg.norm(mean_up)
    centres = np.array([cam.centre for cam in cameras])
    if len(centres) < 3:
        return mean_up
    _, spread, axes = np.linalg.svd(centres - centres.mean(axis=0))
    if spread[1] < 1e-3 * spread[0]:
        return mean_up
    normal = axes[2]
    return normal if normal @ mean_up >= 0 else -normal


def ground_axes(up: np.ndarray) -> tuple[np.ndarray, str, np.ndarray, str]:
    """Two unit axes spanning the plane normal to ``up`` (right-handed with it) and their
    names: the world axes (``x`` and ``y`` for ``up`` along z) when ``up`` is one, else "a" and
    "b" in that plane."""
    first = (int(np.argmax(np.abs(up))) + 1) % 3
    a = np.eye(3)[first] - up[first] * up
    a /= np.linalg.norm(a)
    b = np.cross(up, a)
    return a, axis_name(a, "a"), b, axis_name(b, "b")


def axis_name(axis: np.ndarray, fallback: str) -> str:
    """``"x"``, ``"-z"``... when the unit ``axis`` is a world axis, else ``fallback``."""
    k = int(np.argmax(np.abs(axis)))
    if abs(axis[k]) < 0.99:
        return fallback
    return AXES[k] if axis[k] > 0 else f"-{AXES[k]}"


def layout_figure(cameras: list[Camera], subject: np.ndarray, up: np.ndarray, folder: Path) -> str:
    """Top and side views of the cameras (dots, arrows along the optical axis, names) around
    the subject's points ``(N, 3)`` (metres), in metres."""
    a, a_name, b, b_name = ground_axes(up)
    centres = np.array([cam.centre for cam in cameras])
    axes_dirs = np.array([cam.viewing_direction for cam in cameras])
    target = subject.mean(axis=0)
    length = 0.25 * np.median(np.linalg.norm(centres - target, axis=1))
    fig = new_figure(12, 5.6)
    top, side = fig.subplots(1, 2)
    height_name = axis_name(up, "up")
    for ax, (h, h_name), (v, v_name), title in (
        (top, (a, a_name), (b, b_name), "seen from above"),
        (side, (a, a_name), (up, height_name), "seen from the side"),
    ):
        ax.scatter(subject @ h, subject @ v, s=1, color="#999999", label="subject (mesh vertices)")
        ax.scatter(centres @ h, centres @ v, s=30, color="#d62728", zorder=3, label="camera centre")
        ax.quiver(
            centres @ h,
            centres @ v,
            length * (axes_dirs @ h),
            length * (axes_dirs @ v),
            angles="xy",
            scale_units="xy",
            scale=1,
            width=0.004,
            color="#d62728",
            label="viewing direction",
        )
        ax.set_aspect("equal", adjustable="datalim")
        ax.set_xlabel(f"{h_name} (m)")
        ax.set_ylabel(f"{v_name} (m)")
        ax.set_title(f"Cameras and subject, {title}", fontsize=10)
        ax.grid(alpha=0.3)
    for cam, x, y in zip(cameras, centres @ a, centres @ b):
        top.annotate(cam.name, (x, y), xytext=(4, 4), textcoords="offset points", fontsize=7)
    fig.legend(*top.get_legend_handles_labels(), loc="outside lower center", ncols=3, fontsize=9)
    return save(fig, folder, "camera_layout.png")
