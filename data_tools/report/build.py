"""The report of one run: OUT/report/index.html and its PNG figures, from the sections of
:mod:`.score_sections` and :mod:`.view_sections`; each section says what it cannot show."""

from __future__ import annotations

from pathlib import Path

import matplotlib

from data_tools.files.atomic import replaced_folder
from data_tools.pipeline.derived import made_from_meshes
from data_tools.pipeline.outdir import locked
from data_tools.report.inputs import Run, load_run
from data_tools.report.keypoint_section import keypoint_section
from data_tools.report.options import ReportOptions
from data_tools.report.page import listing, paragraph, write_page
from data_tools.report.score_sections import joint_section, reconstruction_section, timing_section
from data_tools.report.style import track_label
from data_tools.report.view_sections import (
    calibration_section,
    layout_section,
    skeleton_section,
    zncc_section,
)


def write_report(out: Path, capture: Path | None, options: ReportOptions) -> Path:
    """Write OUT/report/ (index.html and its PNGs), replacing an earlier report once complete;
    under OUT's lock, so that no other command changes what it shows meanwhile."""
    with locked(out):
        page = _written(load_run(out, capture), out, options)
        made_from_meshes(out)
    return page


def _written(run: Run, out: Path, options: ReportOptions) -> Path:
    # Names (cameras, methods) are drawn as given: "$" is no mathtext delimiter here.
    with (
        matplotlib.rc_context({"text.parse_math": False}),
        replaced_folder(Path(out) / "report", force=True) as folder,
    ):
        sections = [
            make(run, folder, options)
            for make in (
                joint_section,
                keypoint_section,
                reconstruction_section,
                timing_section,
                zncc_section,
                skeleton_section,
                calibration_section,
                layout_section,
            )
        ]
        write_page(folder / "index.html", f"mvcap report: {Path(out).name}", intro(run), sections)
    return Path(out) / "report" / "index.html"


def intro(run: Run) -> list[str]:
    """What the run is, and what the report could not find."""
    facts = [f"Run: {run.out}"]
    if run.capture:
        cams = run.capture.cameras
        facts.append(
            f"Capture: {run.capture.root} ({len(cams)} cameras, {cams[0].width}x{cams[0].height})"
        )
    if run.frames:
        count = f"{len(run.frames)} frame{'s' if len(run.frames) > 1 else ''}"
        facts.append(f"Meshes: {count} ({run.frames[0]} .. {run.frames[-1]})")
    label = run.main_track
    if label:
        track = run.tracks[label]
        facts.append(f"Track: {track_label(label, run.method(label))}, {len(track.frames)} frames")
    skipped = list(run.missing)
    if run.result:
        skipped += [f"eval: {part}: {why}" for part, why in run.result["skipped"].items()]
    blocks = [listing(facts)]
    if skipped:
        blocks += [paragraph("Not shown, and why:"), listing(skipped)]
    return blocks
