"""`mvcap skeleton` on views that cannot be fitted as they are (issue 27, items 8 and 16):
masks that are all foreground (every mask of the frame white: still running after 180 s in the
tracker's nearest-neighbour search) are left out as `mvcap recon` leaves them, or refused in
one line; a subject that runs off an image (the top rows cropped, cy adjusted: the head cut by
the border) is said, and the outline along the border is no rim of the body."""

from __future__ import annotations

import dataclasses
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import cv2
import numpy as np
import pytest

from data_tools.capture.load import load_capture
from data_tools.cli import main
from data_tools.skeleton.frame import frame_views
from data_tools.skeleton.rims import border_sides, rim_rays
from recon.calibration import write_colmap_text

ROOT = Path(__file__).resolve().parents[2]
CROPPED = ("cam00", "cam03")
WHITE = "cam05"


@pytest.fixture(scope="module")
def human(tmp_path_factory) -> Path:
    """The humanoid at frame 0, 8 cameras at 240x180 (its true skeleton in skeleton.json)."""
    cap = tmp_path_factory.mktemp("views") / "cap"
    synth = ["synth", "humanoid", str(cap), "--frames", "0:1", "--cameras", "8"]
    assert main([*synth, "--resolution", "240x180", "--quiet"]) == 0
    return cap


def _whiten(cap: Path, camera: str) -> None:
    for path in (cap / "masks" / camera).glob("*.png"):
        cv2.imwrite(str(path), np.full(cv2.imread(str(path), 0).shape, 255, np.uint8))


def _crop_top(cap: Path, cameras: tuple[str, ...], rows: int) -> None:
    """The top ``rows`` of ``cameras``' images and masks cut off, their cy and height moved."""
    loaded = load_capture(cap)
    for name in cameras:
        for path in [*(cap / "images" / name).glob("*.png"), *(cap / "masks" / name).glob("*")]:
            cv2.imwrite(str(path), cv2.imread(str(path), cv2.IMREAD_UNCHANGED)[rows:])
    cams = []
    for cam in loaded.cameras:
        if cam.name in cameras:
            K = cam.K.copy()
            K[1, 2] -= rows
            cam = dataclasses.replace(cam, K=K, height=cam.height - rows)
        cams.append(cam)
    shutil.rmtree(cap / "calibration")
    write_colmap_text(cams, cap / "calibration")


def test_every_mask_white_is_one_line_at_once(human, tmp_path):
    cap = tmp_path / "cap"
    shutil.copytree(human, cap)
    for folder in (cap / "masks").iterdir():
        _whiten(cap, folder.name)
    before = (cap / "skeleton.json").read_bytes()
    done = subprocess.run(
        [sys.executable, "-m", "data_tools.cli", "skeleton", str(cap), "--method", "hull"]
        + ["--force"],
        env={**os.environ, "PYTHONPATH": str(ROOT)},
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert done.returncode == 1
    assert done.stderr.splitlines() == [
        "mvcap skeleton: error: frame 000000: 0 of 8 cameras have a silhouette in their mask, "
        "the fit needs two (mask is at least 99% foreground, no silhouette to carve: "
        + ", ".join(f"cam{i:02d}" for i in range(8))
        + ")"
    ]
    assert (cap / "skeleton.json").read_bytes() == before


def test_no_rim_runs_along_the_border_of_an_image(human, tmp_path):
    cap = tmp_path / "cap"
    shutil.copytree(human, cap)
    _crop_top(cap, ("cam00",), 40)
    views = frame_views(load_capture(cap))
    camera, mask = views.cameras[0], views.masks[0]
    assert border_sides(mask) == ["top"] and mask[0].sum() > 10
    origins, directions = rim_rays([camera], [mask], np.zeros(3), 0.001)
    # back into pixels: the outline's pixels, none of them on the top row
    pixels = camera.project(origins + 4 * directions)[0]
    assert len(pixels) > 100 and pixels[:, 1].min() > 0.5


def test_views_white_or_running_off_the_image_are_left_out_or_said(human, tmp_path, capsys):
    cap = tmp_path / "cap"
    shutil.copytree(human, cap)
    truth = json.loads((cap / "skeleton.json").read_text())
    _whiten(cap, WHITE)
    _crop_top(cap, CROPPED, 50)
    assert main(["skeleton", str(cap), "--method", "hull", "--force"]) == 0
    said = capsys.readouterr().out
    assert "hull on 7 cameras" in said
    assert f"left out: mask is at least 99% foreground, no silhouette to carve: {WHITE}" in said
    assert (
        "the subject runs off the image in cam00 (top), cam03 (top): those outlines were left "
        "out of the fit"
    ) in said
    record = json.loads((cap / "skeleton_fit.json").read_text())
    assert WHITE not in record["cameras"] and record["off_image"] == {c: ["top"] for c in CROPPED}
    assert _worst_joint_m(truth, json.loads((cap / "skeleton.json").read_text())) < 0.05


def _worst_joint_m(truth: dict, fitted: dict) -> float:
    """The largest joint distance, metres, of the two skeletons, left and right as they fit
    best (the hull method cannot tell them apart)."""
    a = {j["name"]: np.array(j["position"]) for j in truth["joints"]}
    b = {j["name"]: np.array(j["position"]) for j in fitted["joints"]}

    def mirrored(name: str) -> str:
        side = {"l_": "r_", "r_": "l_"}.get(name[:2])
        return side + name[2:] if side else name

    return min(max(np.linalg.norm(a[n] - b[f(n)]) for n in a) for f in (str, mirrored))
