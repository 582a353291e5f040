"""Seconds per frame of each stage: the reconstruction's stages and the tracker, stacked."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib import colormaps

from data_tools.report.style import frame_axis, new_figure, save

MAX_BARS = 150


def stage_table(recon: dict[str, dict[str, float]], tracking: dict[str, float]) -> dict:
    """``{stage: (T,) float64 seconds}`` over the union of frames (0 where a stage has no
    record), the recon stages in the order first seen, ``tracking`` last; and the frames."""
    frames = sorted(set(recon) | set(tracking), key=int)
    stages = list(dict.fromkeys(stage for seconds in recon.values() for stage in seconds))
    table = {
        f"recon: {stage}": np.array([recon.get(f, {}).get(stage, 0.0) for f in frames])
        for stage in stages
    }
    if tracking:
        table["tracking"] = np.array([tracking.get(f, 0.0) for f in frames])
    return {"frames": frames, "stages": table}


def timing_figure(table: dict, folder: Path) -> str | None:
    """Stacked bars of seconds per frame and stage (of the mean over runs of consecutive
    frames where there are more than :data:`MAX_BARS`); ``None`` when nothing was timed."""
    frames, stages = table["frames"], table["stages"]
    if not frames:
        return None
    fig = new_figure(9, 3.8)
    ax = fig.add_subplot()
    numbers = np.array([int(f) for f in frames])
    groups = np.array_split(np.arange(len(frames)), min(len(frames), MAX_BARS))
    centres = np.array([numbers[g].mean() for g in groups])
    width = 0.8 * max(1.0, (numbers[-1] - numbers[0] + 1) / len(groups))
    colours = colormaps["tab10"]
    bottom = np.zeros(len(groups))
    for i, (stage, seconds) in enumerate(stages.items()):
        means = np.array([seconds[g].mean() for g in groups])
        ax.bar(centres, means, bottom=bottom, width=width, color=colours(i % 10), label=stage)
        bottom += means
    frame_axis(ax, frames)
    ax.set_ylabel("seconds")
    per_bar = len(frames) / len(groups)
    title = "Wall time per frame and stage"
    ax.set_title(title if per_bar == 1 else f"{title} (mean of about {per_bar:.0f} frames a bar)")
    ax.grid(axis="y", alpha=0.3)
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1), fontsize=9)
    return save(fig, folder, "timings.png")
