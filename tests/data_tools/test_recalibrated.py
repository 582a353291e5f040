"""A capture recalibrated after a run: `mvcap recon` redoes its frames with the new cameras
instead of keeping meshes carved with the old ones."""

from dataclasses import replace

import numpy as np

from data_tools.capture.load import load_capture
from data_tools.cli import main
from data_tools.reconstruction.files import frame_record
from data_tools.reconstruction.provenance import calibration_digest
from recon.calibration import read_colmap, write_colmap_text

RECON = ["--no-refine", "--voxel", "0.04"]


def test_a_recalibrated_capture_has_its_frames_redone(tmp_path, capsys):
    """One camera moved 3 cm along its image's x axis in the calibration (as a rig knocked
    and calibrated again): both frames are reconstructed again, their records name the new
    cameras, and a run after that keeps them."""
    capture, out = tmp_path / "cap", tmp_path / "out"
    synth = ["synth", "paper-cg", str(capture), "--frames", "0:2", "--cameras", "6"]
    assert main([*synth, "--resolution", "80x60", "--quiet"]) == 0
    assert main(["recon", str(capture), str(out), *RECON]) == 0
    before = (out / "meshes" / "000000.ply").read_bytes()
    old = frame_record(out / "meshes", "000000").calibration
    cameras = read_colmap(capture / "calibration")
    cameras[2] = replace(cameras[2], t=cameras[2].t - np.array([0.03, 0.0, 0.0]))
    write_colmap_text(cameras, capture / "calibration")
    capsys.readouterr()
    assert main(["recon", str(capture), str(out), *RECON]) == 0
    said = capsys.readouterr().out
    assert "already complete" not in said
    assert "frame 000000 (1/2): " in said and "frame 000001 (2/2): " in said
    new = calibration_digest(load_capture(capture).cameras)
    assert new != old
    for frame in ("000000", "000001"):
        assert frame_record(out / "meshes", frame).calibration == new
    assert (out / "meshes" / "000000.ply").read_bytes() != before
    assert main(["recon", str(capture), str(out), *RECON]) == 0
    assert capsys.readouterr().out.count("already complete") == 2
