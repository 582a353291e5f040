"""`mvcap skeleton` keeps the subject's left on its left: a fit whose detector knows which way
the subject faces writes skeleton.json with the left joints where the true left joints are,
with no allowance for a mirrored skeleton.

The humanoid at frame 0 (facing -Y, its left on +X, as the generator makes it), 4 cameras at
320x240; the pose detector is stood in for by the true joints projected into each view with
MediaPipe's landmark numbers (the person's own left on the odd landmarks), 1.5 pixels of noise
added, stored as the keypoint step stores a detector's (CAPTURE/keypoints/). Everything after
it runs: the triangulation (which would put a view read mirrored back), the template's spine;
the hull of 4 views is loose, so the joints are the keypoints' and the hull method is not
consulted. Measured: 1.3 cm mean, 3.1 cm at the worst joint (1.5 px is about 1.5 cm at 4.4 m),
38 cm mean from the truth with left and right exchanged."""

import json

import numpy as np

from data_tools.capture.load import load_capture
from data_tools.cli import main
from data_tools.files.digest import file_digest
from data_tools.files.keypoints import Detected, keypoints_path, write_keypoints
from data_tools.files.skeleton import read_skeleton
from data_tools.files.track import read_track

# MediaPipe landmark -> the joint it is put on (ears both at the head's centre, the hand's
# wrist and knuckles at the hand's).
LANDMARKS = {7: "head", 8: "head", 11: "l_shoulder", 12: "r_shoulder", 13: "l_elbow"}
LANDMARKS |= {14: "r_elbow", 15: "l_hand", 17: "l_hand", 19: "l_hand", 16: "r_hand"}
LANDMARKS |= {18: "r_hand", 20: "r_hand", 23: "l_hip", 24: "r_hip", 25: "l_knee"}
LANDMARKS |= {26: "r_knee", 27: "l_ankle", 28: "r_ankle"}


def test_the_written_skeleton_has_the_subjects_left_on_its_left(tmp_path):
    root = tmp_path / "cap"
    args = ["synth", "humanoid", str(root), "--frames", "0:1", "--cameras", "4"]
    assert main([*args, "--resolution", "320x240", "--quiet"]) == 0
    (root / "skeleton.json").unlink()
    truth = read_track(root / "ground_truth" / "joints.json")
    at = truth.positions_of("000000")
    capture = load_capture(root, with_skeleton=False)
    rng = np.random.default_rng(0)
    stored = {}
    for camera in capture.cameras:
        uv, confidence = np.full((33, 2), np.nan), np.zeros(33)
        for k, joint in LANDMARKS.items():
            uv[k] = camera.project(at[None, truth.joints.index(joint)])[0][0]
            confidence[k] = 0.9
        uv += rng.normal(0.0, 1.5, uv.shape)
        digest = file_digest(capture.image_paths[camera.name]["000000"])
        stored[camera.name] = Detected(uv, confidence, 0, digest, "the true joints")
    write_keypoints(keypoints_path(root, "000000"), stored)
    assert main(["skeleton", str(root)]) == 0
    record = json.loads((root / "skeleton_fit.json").read_text())
    assert record["method"] == "keypoints" and record["mirrored_views"] == []
    fitted = read_skeleton(root / "skeleton.json")
    assert list(fitted.names) == truth.joints
    error = np.linalg.norm(fitted.positions - at, axis=1)
    assert error.mean() < 0.015 and error.max() < 0.04, dict(zip(truth.joints, error.round(3)))
