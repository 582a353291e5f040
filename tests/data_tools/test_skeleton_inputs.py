"""skeleton_fit.json records what the fit read, and a kept skeleton.json says when the capture's
frame is no longer what it was fitted to (beyond issue 27's list: a record of how an output was
made, for every output)."""

from __future__ import annotations

import shutil

import cv2
import numpy as np

from data_tools.capture.load import load_capture
from data_tools.cli import main
from data_tools.files.jsonio import write_json
from data_tools.skeleton.inputs import FIT_RECORD, fit_inputs


def test_a_kept_skeleton_says_its_frame_was_ingested_again(tracked_run, tmp_path, capsys):
    capture = tmp_path / "cap"
    shutil.copytree(tracked_run[0], capture)
    inputs = fit_inputs(load_capture(capture), "000000", None)
    assert sorted(inputs["files"])[:2] == ["images/cam00/000000.png", "images/cam01/000000.png"]
    write_json(capture / FIT_RECORD, {"frame": "000000", "inputs": inputs})
    assert main(["skeleton", str(capture)]) == 1
    assert capsys.readouterr().err.strip().endswith("exists (--force replaces it)")
    mask = capture / "masks" / "cam01" / "000000.png"
    cv2.imwrite(str(mask), np.zeros((72, 96), np.uint8))
    assert main(["skeleton", str(capture)]) == 1
    (line,) = capsys.readouterr().err.strip().splitlines()
    assert line.endswith(
        "(--force replaces it; it was fitted to other images, masks or calibration than "
        "frame 000000 has now)"
    )
