"""Which of a frame's masks give a silhouette: an empty mask says nothing about the shape, and
one that is (almost) all foreground carves nothing and has no outline."""

from __future__ import annotations

import numpy as np

FULL = 0.99  # a mask this much foreground carves nothing


def mask_problem(levels: np.ndarray) -> str:
    """Why a mask (``(H, W) uint8`` grey levels, foreground > 127) gives no silhouette, or
    ``""`` when it does."""
    foreground = levels > 127
    if not foreground.any():
        if levels.max() == 1:
            return "empty mask: it holds only 0 and 1, and foreground is > 127 (store 0 and 255)"
        return "empty mask"
    if foreground.mean() >= FULL:
        return f"mask is at least {FULL:.0%} foreground, no silhouette to carve"
    return ""


def grouped(named: list[tuple[str, str]]) -> tuple[str, ...]:
    """``("empty mask: cam01, cam02", ...)``: the cameras by reason, in order of the first."""
    cameras: dict[str, list[str]] = {}
    for camera, reason in named:
        cameras.setdefault(reason, []).append(camera)
    return tuple(f"{reason}: {', '.join(names)}" for reason, names in cameras.items())
