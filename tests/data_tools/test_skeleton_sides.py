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
38 cm mean from the truth with left and right exchanged. And where most views read the fitted
frame mirrored (a detector takes a person seen from behind as facing it), the frames after it
put left and right back (38 cm mean before they did)."""

import json

import numpy as np
from scipy.spatial.transform import Rotation

from data_tools.capture.load import load_capture
from data_tools.cli import main
from data_tools.detect.landmarks import MIRROR
from data_tools.files.digest import file_digest
from data_tools.files.keypoints import Detected, keypoints_path, write_keypoints
from data_tools.files.skeleton import read_skeleton
from data_tools.files.track import read_track
from data_tools.skeleton.keypoints import left_right_over_frames
from tracking.human import MIRRORED, human_template
from tracking.skeleton import Skeleton

# MediaPipe landmark -> the joint it is put on (ears both at the head's centre, the hand's
# wrist and knuckles at the hand's).
LANDMARKS = {7: "head", 8: "head", 11: "l_shoulder", 12: "r_shoulder", 13: "l_elbow"}
LANDMARKS |= {14: "r_elbow", 15: "l_hand", 17: "l_hand", 19: "l_hand", 16: "r_hand"}
LANDMARKS |= {18: "r_hand", 20: "r_hand", 23: "l_hip", 24: "r_hip", 25: "l_knee"}
LANDMARKS |= {26: "r_knee", 27: "l_ankle", 28: "r_ankle"}


def humanoid(root, frames: str, cameras: int = 4) -> None:
    """The humanoid's ``frames`` in ``cameras`` cameras at 320x240, without skeleton.json."""
    args = ["synth", "humanoid", str(root), "--frames", frames, "--cameras", str(cameras)]
    assert main([*args, "--resolution", "320x240", "--quiet"]) == 0
    (root / "skeleton.json").unlink()


def store_detections(root, mirrored: dict[str, list[int]] | None = None) -> None:
    """The true joints' projections, 1.5 pixels of noise, as every frame's stored keypoints;
    at a frame of ``mirrored`` the views it lists read with left and right exchanged (as a
    detector labels a person seen from behind)."""
    truth = read_track(root / "ground_truth" / "joints.json")
    capture = load_capture(root, with_skeleton=False)
    rng = np.random.default_rng(0)
    for frame in capture.frames:
        at = truth.positions_of(frame)
        stored = {}
        for v, camera in enumerate(capture.cameras):
            uv, confidence = np.full((33, 2), np.nan), np.zeros(33)
            for k, joint in LANDMARKS.items():
                uv[k] = camera.project(at[None, truth.joints.index(joint)])[0][0]
                confidence[k] = 0.9
            uv += rng.normal(0.0, 1.5, uv.shape)
            if v in (mirrored or {}).get(frame, []):
                uv = uv[MIRROR]
            digest = file_digest(capture.image_paths[camera.name][frame])
            stored[camera.name] = Detected(uv, confidence, 0, digest, "the true joints")
        write_keypoints(keypoints_path(root, frame), stored)


def fitted_errors(root, frame: str) -> np.ndarray:
    """``(16,)`` metres: each joint of the written skeleton.json from the true one at
    ``frame``, the joints in the same order by name."""
    truth = read_track(root / "ground_truth" / "joints.json")
    fitted = read_skeleton(root / "skeleton.json")
    assert list(fitted.names) == truth.joints
    return np.linalg.norm(fitted.positions - truth.positions_of(frame), axis=1)


def test_the_written_skeleton_has_the_subjects_left_on_its_left(tmp_path):
    root = tmp_path / "cap"
    humanoid(root, "0:1")
    store_detections(root)
    assert main(["skeleton", str(root)]) == 0
    record = json.loads((root / "skeleton_fit.json").read_text())
    assert record["method"] == "keypoints" and record["mirrored_views"] == []
    error = fitted_errors(root, "000000")
    assert error.mean() < 0.015 and error.max() < 0.04, error.round(3)


def test_a_fitted_frame_most_views_read_mirrored_is_put_right_by_the_others(tmp_path, capsys):
    """Three of the four views read left for right at the fitted frame (from behind, a
    detector takes a person as facing it): that frame's own triangulation mirrors the whole
    skeleton; the five frames after it, read right, put it back, and the line and
    skeleton_fit.json say so."""
    root = tmp_path / "cap"
    humanoid(root, "0:6")
    store_detections(root, {"000000": [1, 2, 3]})
    assert main(["skeleton", str(root)]) == 0
    line = capsys.readouterr().out
    assert "left and right exchanged: most of the fitted frame's views read them mirrored, " in line
    assert "5 of the 5 frames after it the other way" in line
    record = json.loads((root / "skeleton_fit.json").read_text())
    assert record["left_right"] == {
        "frames_as_fitted": 0,
        "frames_mirrored": 5,
        "fitted_frame_mirrored": True,
    }
    error = fitted_errors(root, "000000")
    assert error.mean() < 0.015 and error.max() < 0.04, error.round(3)


def test_on_a_tight_hull_too_the_frames_after_put_left_and_right_back(tmp_path):
    """Eight views, a tight hull (the fit refined on it, the arms checked, the hull method
    compared), five of them read mirrored at the fitted frame: the frames after it, read
    right, exchange the fitted skeleton's left and right (its radii with them)."""
    root = tmp_path / "cap"
    humanoid(root, "0:4", cameras=8)
    store_detections(root, {"000000": [0, 1, 2, 3, 4]})
    assert main(["skeleton", str(root)]) == 0
    record = json.loads((root / "skeleton_fit.json").read_text())
    assert record["refined"] is not None and record["left_right"]["fitted_frame_mirrored"]
    error = fitted_errors(root, "000000")
    assert error.mean() < 0.015 and error.max() < 0.04, error.round(3)


def test_left_and_right_are_followed_through_a_half_turn():
    """The subject turns half round over the window, some frames read mirrored: each frame is
    read as the one before (the turn followed, not judged against the first frame's places),
    and a fitted frame read right stays so."""
    rest = human_template()[0]
    mirror = np.array(MIRRORED)
    turns = [Rotation.from_rotvec([0, 0, a]).as_matrix() for a in np.linspace(0, np.pi, 12)]
    truth = np.stack([rest.positions @ R.T for R in turns])
    read = truth.copy()
    read[[3, 4, 8]] = read[[3, 4, 8]][:, mirror]
    start = Skeleton(rest.names, rest.parents, truth[0])
    kept, aligned, votes = left_right_over_frames(start, read)
    assert kept is start and np.allclose(aligned, truth)
    assert votes == {"frames_as_fitted": 8, "frames_mirrored": 3, "fitted_frame_mirrored": False}
    mirrored = Skeleton(rest.names, rest.parents, truth[0][mirror])
    put_back, aligned, _ = left_right_over_frames(mirrored, read)
    assert np.allclose(put_back.positions, truth[0]) and np.allclose(aligned, truth)
