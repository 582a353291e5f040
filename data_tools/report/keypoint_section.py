"""The report's section on a run without ground truth: the tracked joints against the pose
detector's keypoints in the cameras the skeleton fit left out (OUT/eval_keypoints.json from
`mvcap eval OUT --keypoints`), with the overlays it drew."""

from __future__ import annotations

import shutil
from pathlib import Path

from data_tools.files.jsonio import read_json
from data_tools.report.inputs import Run
from data_tools.report.options import ReportOptions
from data_tools.report.page import Section, figure, note, paragraph, table

RESULT = "eval_keypoints.json"


def keypoint_section(run: Run, folder: Path, options: ReportOptions) -> Section:
    section = Section("Held-out camera: tracked joints against the detector", "keypoints")
    path = Path(run.out) / RESULT
    if not path.is_file():
        section.blocks.append(
            note(
                "No eval_keypoints.json: run `mvcap eval OUT --keypoints` after a skeleton fit "
                "with --exclude CAM."
            )
        )
        return section
    result = read_json(path)
    section.blocks.append(
        paragraph(
            f"{result['frames']} frames. Pixel distance between each tracked joint projected "
            "into a camera the skeleton fit did not use and the keypoint MediaPipe finds there "
            "(frames where the keypoint is confident)."
        )
    )
    for camera, joints in result["cameras"].items():
        rows = [[j, v["median_px"], v["p90_px"], v["frames"]] for j, v in joints.items()]
        section.blocks.append(paragraph(f"Camera {camera}:"))
        section.blocks.append(table(["joint", "median px", "90th percentile px", "frames"], rows))
        for picture in sorted((Path(run.out) / "keypoints").glob(f"{camera}_*.png")):
            shutil.copyfile(picture, folder / f"keypoints_{picture.name}")
            section.blocks.append(
                figure(
                    f"keypoints_{picture.name}",
                    f"tracked skeleton and keypoints in {camera}",
                    f"{picture.stem}: tracked skeleton (lines), detector's keypoints (crosses).",
                )
            )
    return section
