"""`mvcap skeleton` keeps the subject's left on its left: a fit whose detector knows which way
the subject faces writes skeleton.json with the left joints where the true left joints are,
with no allowance for a mirrored skeleton.

The humanoid at frame 0 (facing -Y, its left on +X, as the generator makes it), 4 cameras at
320x240; the pose detector is stood in for by the true joints projected into each view with
MediaPipe's landmark numbers (the person's own left on the odd landmarks), 1.5 pixels of noise
added. Everything after it runs: the triangulation (which would put a view read mirrored back),
the template's spine, the fit to the silhouettes' rims; the hull of 4 views is loose (6.3
times the body), so the hull method is not consulted. Measured: 0.62 cm mean, 1.6 cm at the
worst joint (a hip), 38 cm mean from the truth with left and right exchanged."""

import json

import numpy as np

from data_tools.capture.load import load_capture
from data_tools.cli import main
from data_tools.files.skeleton import read_skeleton
from data_tools.files.track import read_track

# MediaPipe landmark -> the joint it is put on (ears both at the head's centre, the hand's
# wrist and knuckles at the hand's).
LANDMARKS = {7: "head", 8: "head", 11: "l_shoulder", 12: "r_shoulder", 13: "l_elbow"}
LANDMARKS |= {14: "r_elbow", 15: "l_hand", 17: "l_hand", 19: "l_hand", 16: "r_hand"}
LANDMARKS |= {18: "r_hand", 20: "r_hand", 23: "l_hip", 24: "r_hip", 25: "l_knee"}
LANDMARKS |= {26: "r_knee", 27: "l_ankle", 28: "r_ankle"}


def test_the_written_skeleton_has_the_subjects_left_on_its_left(tmp_path, monkeypatch):
    from data_tools.skeleton import keypoints

    root = tmp_path / "cap"
    args = ["synth", "humanoid", str(root), "--frames", "0:1", "--cameras", "4"]
    assert main([*args, "--resolution", "320x240", "--quiet"]) == 0
    (root / "skeleton.json").unlink()
    truth = read_track(root / "ground_truth" / "joints.json")
    at = truth.positions_of("000000")
    cameras = load_capture(root, with_skeleton=False).cameras

    def detector(images):
        uv = np.full((len(cameras), 33, 2), np.nan)
        confidence = np.zeros((len(cameras), 33))
        for v, camera in enumerate(cameras):
            for k, joint in LANDMARKS.items():
                uv[v, k] = camera.project(at[None, truth.joints.index(joint)])[0][0]
                confidence[v, k] = 0.9
        uv += np.random.default_rng(0).normal(0.0, 1.5, uv.shape)
        return keypoints.Detections(uv, confidence, np.zeros(len(cameras), int))

    monkeypatch.setattr(keypoints, "detect_views", detector)
    assert main(["skeleton", str(root)]) == 0
    record = json.loads((root / "skeleton_fit.json").read_text())
    assert record["method"] == "keypoints" and record["mirrored_views"] == []
    fitted = read_skeleton(root / "skeleton.json")
    assert list(fitted.names) == truth.joints
    error = np.linalg.norm(fitted.positions - at, axis=1)
    assert error.mean() < 0.015 and error.max() < 0.04, dict(zip(truth.joints, error.round(3)))
