"""`mvcap import-pose2sim` on the Pose2Sim demo: its TOML calibration, the two videos 8 px
narrower than calibrated, and the one-line errors."""

from __future__ import annotations

import numpy as np
import pytest

from data_tools.capture.load import load_calibration
from data_tools.cli import main
from data_tools.errors import CaptureError
from data_tools.ingest.import_pose2sim import fitted_to_video, import_pose2sim
from recon.calibration import read_pose2sim_toml


def test_the_demo_imports_with_the_cropped_videos_named(tmp_path, shared_data, capsys):
    src = shared_data / "pose2sim-demo"
    assert main(["import-pose2sim", str(src), str(tmp_path / "cap"), "--link"]) == 0
    out = capsys.readouterr().out
    assert out.count("cropped at the right/bottom") == 2 and "cam01" in out and "cam02" in out
    cameras, _ = load_calibration(tmp_path / "cap")
    sizes = {cam.name: (cam.width, cam.height) for cam in cameras}
    assert sizes == {
        "cam01": (1080, 1920),
        "cam02": (1080, 1920),
        "cam03": (1088, 1920),
        "cam04": (1088, 1920),
    }
    toml = {cam.name: cam for cam in read_pose2sim_toml(src / "Calib_scene.toml")}
    for cam in cameras:
        assert np.allclose(cam.K, toml[f"int_{cam.name}_img"].K)  # the origin is kept


def test_a_larger_or_much_smaller_video_is_refused(shared_data):
    camera = read_pose2sim_toml(shared_data / "pose2sim-demo" / "Calib_scene.toml")[0]
    with pytest.raises(CaptureError, match="not a cropped coded frame"):
        fitted_to_video(camera, 1096, 1920)
    with pytest.raises(CaptureError, match="not a cropped coded frame"):
        fitted_to_video(camera, 1040, 1920)


def test_a_broken_calibration_is_one_line(tmp_path, shared_data):
    (tmp_path / "videos").mkdir()
    (tmp_path / "videos" / "cam01.mp4").symlink_to(
        shared_data / "pose2sim-demo" / "videos" / "cam01.mp4"
    )
    (tmp_path / "Calib_scene.toml").write_text('[int_cam01_img]\nname = "int_cam01_img"\n')
    with pytest.raises(CaptureError, match="lacks size, matrix"):
        import_pose2sim(tmp_path, tmp_path / "out")
