"""`--frames` takes frame numbers, as the files are named (issue 27, friction): on the uu capture
(frames 200-259) `mvcap run UU OUT --frames 200:230` said "selects nothing out of 30 frames",
since --frames was positions in the capture's list."""

from __future__ import annotations

import re

import pytest

from data_tools.capture.selection import select
from data_tools.cli import main
from data_tools.errors import CaptureError

FRAMES = [f"{n:06d}" for n in range(200, 260, 2)]


@pytest.mark.parametrize(
    "selection, picked",
    [
        ("200:230", [f"{n:06d}" for n in range(200, 230, 2)]),
        ("200:230:5", ["000200", "000210", "000220"]),
        ("250:", ["000250", "000252", "000254", "000256", "000258"]),
        ("::10", ["000200", "000220", "000240"]),
        ("204", ["000204"]),
    ],
)
def test_frames_are_picked_by_their_numbers(selection, picked):
    assert select(FRAMES, selection) == picked


@pytest.mark.parametrize(
    "selection, message",
    [
        (
            "0:30",
            "--frames '0:30' selects no frame: it takes frame numbers, and the frames are "
            "000200 .. 000258 (30)",
        ),
        ("203", "--frames '203' selects no frame"),
        ("-5:", "--frames '-5:': frame numbers are 0 or more (frames by number"),
    ],
)
def test_a_selection_of_no_frame_says_what_it_takes(selection, message):
    with pytest.raises(CaptureError, match="^" + re.escape(message)):
        select(FRAMES, selection)


def test_recon_picks_frame_numbers_of_a_capture_that_starts_later(tmp_path, capsys):
    cap, out = tmp_path / "cap", tmp_path / "out"
    synth = ["synth", "paper-cg", str(cap), "--frames", "4:10", "--cameras", "4"]
    assert main([*synth, "--resolution", "64x48", "--quiet"]) == 0
    assert sorted(p.name for p in (cap / "images" / "cam00").iterdir())[0] == "000004.png"
    argv = ["recon", str(cap), str(out), "--no-refine", "--voxel", "0.1", "--quiet"]
    assert main([*argv, "--frames", "6:10:2"]) == 0
    assert sorted(p.name for p in (out / "meshes").glob("*.ply")) == ["000006.ply", "000008.ply"]
