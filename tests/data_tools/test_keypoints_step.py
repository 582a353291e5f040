"""Cameras held out of a run, and 2D keypoints as the tracker's evidence, end to end on a small
synthetic human whose detections are simulated from its true joints (no MediaPipe needed)."""

from __future__ import annotations

import json
import shutil

import numpy as np
import pytest

from data_tools.capture.load import load_capture
from data_tools.cli import main
from data_tools.files import toml
from data_tools.files.keypoints import keypoints_path, read_keypoints
from data_tools.files.track import read_track
from data_tools.synth.keypoints import DetectorModel, simulate_keypoints
from data_tools.track.keypoints import TRACKED

HELD_OUT = "cam05"
EXACT = DetectorModel(noise=0.0, lost=0.0, gross=0.0, swapped=0.0, from_behind=0.0)


@pytest.fixture(scope="module")
def human(tmp_path_factory):
    """The humanoid, 6 cameras at 320x240, frames 0-3, its meshes at 4 cm."""
    root = tmp_path_factory.mktemp("kp")
    capture = root / "cap"
    args = ["synth", "humanoid", str(capture), "--frames", "0:4", "--cameras", "6"]
    assert main([*args, "--resolution", "320x240", "--quiet"]) == 0
    recon = ["recon", str(capture), str(root / "out"), "--voxel", "0.04", "--no-refine"]
    assert main([*recon, "--exclude", HELD_OUT, "--quiet"]) == 0
    return capture


def one_line_error(capsys, command: str) -> str:
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(f"mvcap {command}: error: "), err
    return err[0]


def test_a_held_out_camera_is_left_out_of_the_meshes_and_recorded(human, capsys):
    out = human.parent / "out"
    with np.load(out / "meshes" / "000000.vis.npz") as vis:
        assert HELD_OUT not in vis["cameras"].tolist() and len(vis["cameras"]) == 5
    assert toml.read_toml(out / "config.toml")["cameras"]["exclude"] == [HELD_OUT]
    again = ["recon", str(human), str(out), "--voxel", "0.04", "--no-refine", "--quiet"]
    assert main(again) == 1
    assert "cameras.exclude" in one_line_error(capsys, "recon")
    assert main([*again, "--exclude", "cam99"]) == 1
    assert "no such camera" in one_line_error(capsys, "recon")


def test_left_and_right_mixed_up_from_behind_are_read_mirrored(human, tmp_path, capsys):
    """Every view that sees the humanoid's back labels it as if from the front: the tracker
    reads exactly those views mirrored (where the two readings differ by more than a few
    pixels: a view from the side sees left and right alike), and tracks as well as from
    detections labelled right."""
    capture = tmp_path / "cap"
    shutil.copytree(human, capture, ignore=shutil.ignore_patterns("keypoints"))
    shutil.copytree(human.parent / "out" / "meshes", tmp_path / "out" / "meshes")
    simulate_keypoints(capture, DetectorModel(noise=0.0, lost=0.0, gross=0.0, from_behind=1.0))
    track = ["track", str(capture), str(tmp_path / "out"), "--exclude", HELD_OUT, "--quiet"]
    assert main(track) == 0
    record = json.loads((tmp_path / "out" / "track.json").read_text())
    loaded = load_capture(capture)
    truth = read_track(capture / "ground_truth" / "joints.json")
    for frame in record["frames"][1:]:
        at = dict(zip(truth.joints, truth.positions_of(frame["frame"])))
        stored = read_keypoints(keypoints_path(capture, frame["frame"]))
        mirrored, clear = [], []
        for cam in loaded.cameras[:5]:
            (left, right), _ = cam.project(np.array([at["l_shoulder"], at["r_shoulder"]]))
            if np.linalg.norm(left - right) > 5:
                clear.append(cam.name)
                if np.allclose(stored[cam.name].uv[11], right, atol=0.01):
                    mirrored.append(cam.name)
        assert mirrored and len(clear) >= 3
        assert [c for c in frame["mirrored_views"] if c in clear] == mirrored
        assert frame["keypoint_px"] < 1.0


def test_the_tracker_fits_the_keypoints_and_is_scored_in_the_held_out_camera(human, capsys):
    """Exact detections: the track's keypoint residual is a fraction of a pixel, and in the
    held-out camera, which neither the meshes nor the tracker saw, the tracked joints land
    within a few pixels of where the detector put them; track.json says what was used."""
    simulate_keypoints(human, EXACT)
    out = human.parent / "out"
    assert main(["track", str(human), str(out), "--exclude", HELD_OUT, "--quiet"]) == 0
    said = capsys.readouterr().out
    assert f"keypoints    {len(TRACKED)} joints in 5 cameras" in said
    record = json.loads((out / "track.json").read_text())
    used = record["tracker"]["keypoints"]
    assert used["cameras"] == [f"cam0{i}" for i in range(5)]
    assert all(np.isfinite(f["keypoint_px"]) for f in record["frames"])
    assert main(["eval", str(out), "--keypoints", "--capture", str(human)]) == 0
    said = capsys.readouterr().out
    assert f"keypoints {HELD_OUT} (held out of everything)" in said
    scores = json.loads((out / "eval_keypoints.json").read_text())["cameras"][HELD_OUT]
    medians = [scores[n]["median_px"] for n in TRACKED if scores[n]["median_px"] is not None]
    assert len(medians) >= 10 and np.median(medians) < 3.0, scores


def test_changed_keypoints_redo_the_tracking(human, tmp_path):
    """The keypoints are an input of the tracking step: other detections, another track."""
    out = human.parent / "run"
    run = ["run", str(human), str(out), "--voxel", "0.04", "--no-refine", "--workers", "1"]
    assert main([*run, "--exclude", HELD_OUT, "--quiet"]) == 0
    first = (out / "track.json").read_bytes()
    assert main([*run, "--exclude", HELD_OUT, "--quiet"]) == 0
    assert (out / "track.json").read_bytes() == first
    path = keypoints_path(human, "000002")
    data = json.loads(path.read_text())
    assert data["cameras"]["cam00"]["detector"].startswith("simulated")
    data["cameras"]["cam00"]["confidence"] = [0.0] * len(data["cameras"]["cam00"]["uv"])
    path.write_text(json.dumps(data))
    assert main([*run, "--exclude", HELD_OUT, "--quiet"]) == 0
    assert (out / "track.json").read_bytes() != first
    kept = json.loads(path.read_text())["cameras"]["cam00"]
    assert kept["detector"].startswith("simulated") and not any(kept["confidence"])
