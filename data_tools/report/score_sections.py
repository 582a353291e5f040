"""The report's sections of scores: joint errors, reconstruction accuracy, seconds per stage."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from data_tools.evaluation.measures import track_seconds
from data_tools.evaluation.tables import comparison_rows
from data_tools.report import curves, timings
from data_tools.report.inputs import Run
from data_tools.report.options import ReportOptions
from data_tools.report.page import Section, figure, note, paragraph, table
from data_tools.report.style import LONG_RUN, track_label

WORST = 10  # frames listed under a long run's summary


def joint_section(run: Run, folder: Path, options: ReportOptions) -> Section:
    section = Section("Joint errors", "joints")
    result = run.result
    name = curves.joint_error_figure(result, folder) if result else None
    if name is None:
        section.blocks.append(
            note("No joint errors: they need eval.json with ground-truth joints.")
        )
        return section
    section.blocks.append(
        figure(
            name,
            "joint error per frame",
            "Mean distance between estimated and true joints per frame, one line per tracker "
            "(the paper's Fig. 8). Shaded: the frames the scene notes as phantom volume or "
            "contact. The dotted line is the reconstruction's voxel size.",
        )
    )
    rows = comparison_rows(result)
    notes = list(result["scene"])
    header = ["track", "mean (cm)", "median (cm)", "worst (cm)", "worst frame"]
    header += [f"mean over {n.replace('_', ' ')} (cm)" for n in notes]
    header.append("median s / frame")
    section.blocks.append(
        table(
            header,
            [
                [
                    track_label(r["track"], r["method"]),
                    r["mean_cm"],
                    r["median_cm"],
                    r["worst_cm"],
                    r["worst_frame"],
                    *[r[f"{n}_mean_cm"] for n in notes],
                    r["median_seconds"],
                ]
                for r in rows
            ],
        )
    )
    return section


def reconstruction_section(run: Run, folder: Path, options: ReportOptions) -> Section:
    section = Section("Reconstruction against ground truth", "reconstruction")
    result = run.result
    name = curves.reconstruction_figure(result, folder) if result else None
    if name is None:
        section.blocks.append(note("No surface scores: they need eval.json with true meshes."))
        return section
    section.blocks.append(
        figure(
            name,
            "reconstruction scores per frame",
            "Top: distance from the reconstructed vertices to the true surface. Middle: share "
            "of the true surface the reconstruction passes near. Bottom: how well a low ZNCC "
            "singles out the wrong vertices (ROC AUC; 0.5 is chance).",
        )
    )
    keys = [
        ("frame", "frame"),
        ("vertices", "vertices"),
        ("accuracy_mean_cm", "mean distance (cm)"),
        ("accuracy_p90_cm", "90th pct (cm)"),
        ("completeness_pct", "complete (%)"),
        ("zncc_auc", "AUC of -ZNCC"),
        ("zncc_median_right", "median ZNCC, right vertices"),
        ("wrong_vertices", "wrong vertices"),
        ("unseen_vertices", "seen by < 2 cameras"),
    ]
    records = result["reconstruction"]
    if len(records) > LONG_RUN:
        section.blocks.append(
            paragraph(f"Over the {len(records)} frames, then the {WORST} worst (90th pct):")
        )
        section.blocks.append(table([h for _, h in keys], summary_rows(records, keys)))
        records = sorted(records, key=lambda r: r["accuracy_p90_cm"], reverse=True)[:WORST]
    rows = [[r.get(k) for k, _ in keys] for r in records]
    section.blocks.append(table([h for _, h in keys], rows))
    return section


def summary_rows(records: list[dict], keys: list[tuple[str, str]]) -> list[list]:
    """Mean, median and largest over ``records`` of every numeric column but the frame's."""
    rows = []
    for label, reduce in (("mean", np.mean), ("median", np.median), ("largest", np.max)):
        row = [label]
        for key, _ in keys[1:]:
            values = [r[key] for r in records if isinstance(r.get(key), (int, float))]
            row.append(float(reduce(values)) if values else None)
        rows.append(row)
    return rows


def timing_section(run: Run, folder: Path, options: ReportOptions) -> Section:
    section = Section("Time per frame", "timings")
    recon = {f: r["seconds"] for f, r in run.recon.items()}
    label = run.main_track
    tracking = track_seconds(run.tracks[label]) if label else {}
    stages = timings.stage_table(recon, tracking)
    name = timings.timing_figure(stages, folder)
    if name is None:
        section.blocks.append(note("No timings: no <frame>.json from recon and no track.json."))
        return section
    section.blocks.append(
        figure(name, "seconds per frame and stage", "Seconds per frame, stacked by stage.")
    )
    rows = [
        [stage, float(np.median(seconds)), float(np.sum(seconds))]
        for stage, seconds in stages["stages"].items()
    ]
    section.blocks.append(table(["stage", "median s / frame", "total s"], rows))
    return section
