"""Frame rates bounded where they enter (issue 27, item 7): --fps, capture.json and a BVH clip's
Frame Time outside 0.1-10000 fps are one line before anything is written, so the next `track`
is not told that OUT "already holds" the outputs of a run that failed."""

from __future__ import annotations

import hashlib
import shutil
from pathlib import Path

import pytest

from data_tools.cli import main


@pytest.fixture(scope="module")
def reconstructed(tmp_path_factory) -> tuple[Path, Path]:
    root = tmp_path_factory.mktemp("fps")
    capture, out = root / "cap", root / "out"
    argv = ["synth", "paper-cg", str(capture), "--frames", "0:2", "--cameras", "4"]
    assert main([*argv, "--resolution", "160x120", "--quiet"]) == 0
    assert main(["recon", str(capture), str(out), "--voxel", "0.05", "--workers", "1"]) == 0
    return capture, out


def _files(root: Path) -> dict[str, str]:
    return {
        str(p.relative_to(root)): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(root.rglob("*"))
        if p.is_file()
    }


def _one_error(capfd, argv: list[str]) -> str:
    capfd.readouterr()
    assert main(argv) == 1
    errors = capfd.readouterr().err.strip().splitlines()
    assert len(errors) == 1 and "internal error" not in errors[0], errors
    return errors[0]


@pytest.mark.parametrize("fps", ["1e-300", "1e300", "0", "-25", "nan", "0.05", "20000"])
def test_fps_out_of_range_writes_nothing_and_track_goes_on(fps, reconstructed, tmp_path, capfd):
    capture, reference = reconstructed
    out = tmp_path / "out"
    shutil.copytree(reference, out)
    before = _files(out)
    error = _one_error(capfd, ["track", str(capture), str(out), "--fps", fps])
    assert "--fps" in error and "must be a number in [0.1, 10000] (frames per second)" in error
    assert _files(out) == before
    assert main(["track", str(capture), str(out), "--quiet"]) == 0


def test_capture_json_out_of_range_is_refused_before_tracking(reconstructed, tmp_path, capfd):
    capture, reference = tmp_path / "cap", tmp_path / "out"
    shutil.copytree(reconstructed[0], capture)
    shutil.copytree(reconstructed[1], reference)
    (capture / "capture.json").write_text('{"fps": 1e300}')
    before = _files(reference)
    error = _one_error(capfd, ["track", str(capture), str(reference)])
    assert f"{capture}/capture.json: fps 1e+300: must be a number in [0.1, 10000]" in error
    assert _files(reference) == before


@pytest.mark.parametrize("frame_time", ["0", "1e-300", "-0.01", "100"])
def test_a_bvh_frame_time_out_of_range_is_refused_before_rendering(
    frame_time, shared_data, tmp_path, capfd
):
    lines = (shared_data / "cmu-mocap" / "006_14.bvh").read_text().splitlines()
    clip = tmp_path / "clip.bvh"
    clip.write_text(
        "\n".join(f"Frame Time: {frame_time}" if s.startswith("Frame Time:") else s for s in lines)
    )
    out = tmp_path / "cap"
    argv = ["synth", "bvh", str(clip), str(out), "--stop", "4", "--cameras", "2"]
    error = _one_error(capfd, [*argv, "--resolution", "64x48", "--quiet"])
    assert f"{clip}: Frame Time" in error and "must be a number in [0.0001, 10] (seconds)" in error
    assert sorted(p.name for p in tmp_path.iterdir()) == ["clip.bvh"]
