"""What every figure shares: method names and colours, frame shading, saving as PNG."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure

# The paper's letters for the four trackers of its Fig. 8.
METHOD_LABELS = {
    "icp": "ICP (c)",
    "rho_c": "ρc only (d)",
    "rho_p": "ρp only (e)",
    "full": "ρc + ρp (f)",
}
METHOD_COLOURS = {"icp": "#d62728", "rho_c": "#ff7f0e", "rho_p": "#9467bd", "full": "#1f77b4"}
# Wider lines drawn first, so that methods that agree still show side by side.
METHOD_WIDTHS = {"icp": 3.6, "rho_c": 2.4, "rho_p": 2.8, "full": 1.6}
MAIN_COLOUR = "#222222"
TRUTH_COLOUR = "#ffffff"
NOTE_STYLES = {
    "phantom_frames": ("phantom volume", "#f2c14e"),
    "contact_frames": ("parts in contact", "#7fc8a9"),
}
DPI = 100
LONG_RUN = 60  # frames: beyond, figures draw lines without markers and tables summarise


def track_label(label: str, method: str | None) -> str:
    """Legend text of a track of eval.json: ``track`` is OUT/track.json, others are methods."""
    if label == "track":
        return f"track.json: {METHOD_LABELS.get(method, method or 'unknown method')}"
    return METHOD_LABELS.get(label, label)


def track_style(label: str) -> dict:
    """Line style of a track: the run's own track dashed and dark, drawn over the methods."""
    if label == "track":
        return {"color": MAIN_COLOUR, "linestyle": "--", "linewidth": 1.5, "zorder": 5}
    width = METHOD_WIDTHS.get(label, 2.0)
    return {"color": METHOD_COLOURS.get(label, "#7f7f7f"), "linewidth": width, "zorder": 3}


def shade_notes(ax: Axes, notes: dict[str, list[str]], labelled: bool = True) -> None:
    """Shade the noted frames (e.g. phantom, contact) behind a plot over frame numbers, one
    span per run of consecutive frames; with ``labelled``, each kind of note appears once in
    the legend."""
    for key, frames in notes.items():
        name, colour = NOTE_STYLES.get(key, (key.replace("_", " "), "#cccccc"))
        for i, (first, last) in enumerate(frame_runs(int(f) for f in frames)):
            ax.axvspan(
                first - 0.5,
                last + 0.5,
                color=colour,
                alpha=0.35,
                linewidth=0,
                label=f"{name} frames" if labelled and i == 0 else None,
                zorder=0,
            )


def frame_runs(numbers) -> list[tuple[int, int]]:
    """``[(first, last)]`` of the runs of consecutive integers in ``numbers``."""
    runs: list[list[int]] = []
    for number in sorted(set(numbers)):
        if runs and number == runs[-1][1] + 1:
            runs[-1][1] = number
        else:
            runs.append([number, number])
    return [(a, b) for a, b in runs]


def markers(count: int) -> dict:
    """Point markers for a curve of ``count`` frames, none for long runs (they would merge)."""
    return {"marker": "o", "markersize": 3.5} if count <= LONG_RUN else {}


def frame_axis(ax: Axes, frames: list[str]) -> None:
    """Integer frame numbers on the x axis, at most about 20 ticks."""
    numbers = np.array([int(f) for f in frames])
    step = max(1, int(np.ceil(len(numbers) / 20)))
    ax.set_xticks(numbers[::step])
    ax.set_xlim(numbers.min() - 0.6, numbers.max() + 0.6)
    ax.set_xlabel("frame")


def new_figure(width: float, height: float) -> Figure:
    """A figure of ``width`` x ``height`` inches on the Agg canvas (no display, no pyplot)."""
    return Figure(figsize=(width, height), dpi=DPI, layout="constrained")


def save(fig: Figure, folder: Path, name: str) -> str:
    """Write ``fig`` as ``folder/name`` (PNG) and return ``name`` for the page."""
    fig.savefig(Path(folder) / name, dpi=DPI, facecolor="white")
    return name
