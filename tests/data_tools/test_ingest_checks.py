"""`mvcap ingest` refuses bad numbers and bad inputs in one line before it writes anything
(issue 27, items 3, 17 and 18)."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest

from data_tools.cli import main
from data_tools.errors import CaptureError
from data_tools.ingest.sources import CameraSource, check_in_step
from data_tools.ingest.video import VideoInfo


def _contents(root: Path) -> dict[str, bytes]:
    return {str(p.relative_to(root)): p.read_bytes() for p in root.rglob("*") if p.is_file()}


def _refused(capsys, root, *argv) -> str:
    before = _contents(root)
    assert main(["ingest", str(root), *argv]) == 1
    (line,) = capsys.readouterr().err.strip().splitlines()
    assert _contents(root) == before, "a refused ingest changed the capture"
    return line


@pytest.mark.parametrize(
    "argv, words",
    [
        (["--threshold", "nan"], "--threshold nan: expected noise standard deviations"),
        (["--threshold", "-5", "--force"], "--threshold -5.0: expected"),
        (["--threshold", "inf"], "--threshold inf: expected"),
        (["--threshold", "0"], "--threshold 0.0: expected"),
        (["--shadow-min", "nan"], "--shadow-min nan: expected a brightness ratio from 0 to 1"),
        (["--shadow-min", "1.5"], "--shadow-min 1.5: expected"),
        (["--stride", "0"], "--stride 0: must be >= 1"),
        (["--start", "-1"], "--start -1: must be >= 0"),
        (["--start", "3", "--stop", "2"], "--stop 2: must be above the first frame, 3"),
        (["--offsets", "cam01=-99999"], "--offsets cam01=-99999: beyond the 7 frames of"),
    ],
)
def test_numbers_out_of_range_are_one_line(take, capsys, argv, words):
    assert words in _refused(capsys, take, *argv)


def test_a_background_of_another_size_or_none_is_refused_before_capture_json(
    take, take_video, capsys
):
    """Item 18: capture.json was written, then the command refused."""
    plate = take / "background" / "cam01.png"
    cv2.imwrite(str(plate), np.zeros((240, 320, 3), np.uint8))
    line = _refused(capsys, take)
    assert f"{plate}: background is 320x240 but camera 'cam01' is 96x72" in line
    plate.unlink()
    take_video(take / "background" / "cam01.avi", 3, subject=False, size=(320, 240))
    assert "background is 320x240" in _refused(capsys, take)
    (take / "background" / "cam01.avi").unlink()
    assert "camera 'cam01': no background/cam01.png" in _refused(capsys, take)
    assert not (take / "capture.json").exists()


def _source(name, decoded, declared, suffix=".mp4"):
    info = VideoInfo(Path(f"videos/{name}{suffix}"), decoded, 50.0, 644, 486, declared)
    return CameraSource(name, info, None)


def test_a_camera_that_differs_is_named_with_every_count():
    """Item 17: only cam2's video replaced by a clean 5-frame MJPG among three packed MPEG-4
    videos that decode 426 of 428; the refusal blamed cam1."""
    sources = [
        _source("cam1", 426, 428),
        _source("cam2", 5, 5),
        _source("cam3", 426, 428),
        _source("cam4", 426, 428),
    ]
    with pytest.raises(CaptureError) as refusal:
        check_in_step(sources, None)
    message = str(refusal.value)
    assert message.startswith("videos/cam2.mp4: camera 'cam2': its video decodes 5 of the 5")
    assert "(cam1 426 of 428, cam2 5 of 5, cam3 426 of 428, cam4 426 of 428)" in message
    # One that lost frames beyond the others' shortfall is still refused, with every count.
    sources[1] = _source("cam2", 420, 428)
    with pytest.raises(CaptureError, match=r"camera 'cam2': 6 of the 428 frames .* beyond the 2"):
        check_in_step(sources, None)
    check_in_step([_source(name, 426, 428) for name in ("cam1", "cam3")], None)
