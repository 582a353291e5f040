"""Per-frame curves from eval.json: joint errors of the trackers (the paper's Fig. 8) and the
reconstruction's accuracy, completeness and ZNCC AUC."""

from __future__ import annotations

from pathlib import Path

from data_tools.report.style import (
    frame_axis,
    markers,
    new_figure,
    save,
    shade_notes,
    track_label,
    track_style,
)

ZOOM = 3.0


def joint_error_figure(result: dict, folder: Path) -> str | None:
    """Mean joint error (cm) per frame of every track that has errors; ``None`` when none has.

    The median voxel of the reconstruction is drawn as the mesh resolution, the error the
    paper's full method stays near. When one track's failure dwarfs the others, a second
    panel repeats the curves clipped at :data:`ZOOM` times that resolution.
    """
    tracks = {k: t for k, t in result["tracks"].items() if "errors" in t}
    if not tracks:
        return None
    voxel_cm = 100 * result["voxel_m"] if result.get("voxel_m") else None
    worst = max(max(t["errors"]["mean_cm"]) for t in tracks.values())
    zoom = ZOOM * voxel_cm if voxel_cm and worst > 2 * ZOOM * voxel_cm else None
    fig = new_figure(9, 7.4 if zoom else 4.2)
    panels = fig.subplots(2 if zoom else 1, 1, squeeze=False)[:, 0]
    for ax in panels:
        _joint_error_panel(ax, result, tracks, voxel_cm, labelled=ax is panels[0])
    panels[0].set_title("Joint position error per frame (mean over joints, against ground truth)")
    panels[0].legend(loc="upper left", bbox_to_anchor=(1.01, 1), fontsize=9)
    if zoom:
        panels[1].set_ylim(0, zoom)
        panels[1].set_title(f"The same, up to {zoom:.1f} cm ({ZOOM:g} x the mesh resolution)")
    return save(fig, folder, "joint_errors.png")


def _joint_error_panel(ax, result: dict, tracks: dict, voxel_cm: float | None, labelled: bool):
    shade_notes(ax, result["scene"], labelled=labelled)
    order = sorted(tracks, key=lambda label: label == "track")
    for label in order:
        errors = tracks[label]["errors"]
        ax.plot(
            [int(f) for f in errors["frames"]],
            errors["mean_cm"],
            **markers(len(errors["frames"])),
            label=track_label(label, tracks[label]["method"]) if labelled else None,
            **track_style(label),
        )
    if voxel_cm:
        ax.axhline(
            voxel_cm,
            color="#555555",
            linestyle=":",
            linewidth=1.2,
            label=f"mesh resolution (voxel {voxel_cm:.1f} cm)" if labelled else None,
        )
    frame_axis(ax, result["frames"] or tracks[order[0]]["errors"]["frames"])
    ax.set_ylabel("mean joint position error (cm)")
    ax.set_ylim(bottom=0)
    ax.grid(alpha=0.3)


def reconstruction_figure(result: dict, folder: Path) -> str | None:
    """Accuracy (cm), completeness (%) and ZNCC AUC per frame; ``None`` without ground truth."""
    rows = result["reconstruction"]
    if not rows:
        return None
    frames = [r["frame"] for r in rows]
    numbers = [int(f) for f in frames]
    options = result["options"]
    fig = new_figure(9, 7)
    accuracy, complete, auc = fig.subplots(3, 1, sharex=True)
    for ax in (accuracy, complete, auc):
        shade_notes(ax, result["scene"], labelled=ax is accuracy)
        ax.grid(alpha=0.3)
    dots = markers(len(rows))
    accuracy.plot(numbers, [r["accuracy_mean_cm"] for r in rows], "-", label="mean", **dots)
    accuracy.plot(
        numbers, [r["accuracy_p90_cm"] for r in rows], "--", label="90th percentile", **dots
    )
    accuracy.set_ylabel("distance to true\nsurface (cm)")
    accuracy.set_ylim(bottom=0)
    accuracy.set_title("Reconstruction against the true surface")
    accuracy.legend(loc="upper left", fontsize=9)
    complete.plot(numbers, [r["completeness_pct"] for r in rows], "-", color="#2ca02c", **dots)
    complete.set_ylabel(f"true surface within\n{100 * options['complete_within_m']:g} cm (%)")
    complete.set_ylim(0, 100)
    values = [r.get("zncc_auc") for r in rows]
    auc.plot(
        numbers, [float("nan") if v is None else v for v in values], "-", color="#8c564b", **dots
    )
    auc.axhline(0.5, color="#555555", linestyle=":", label="chance")
    auc.set_ylabel("ROC AUC of -ZNCC")
    auc.set_ylim(0, 1)
    auc.set_title(
        f"Does low ZNCC flag vertices farther than {100 * options['wrong_beyond_m']:g} cm "
        "from the true surface? (1 = perfectly)",
        fontsize=10,
    )
    auc.legend(loc="lower left", fontsize=9)
    frame_axis(auc, frames)
    return save(fig, folder, "reconstruction.png")
