"""`mvcap skeleton`, `mvcap eval --keypoints` and `mvcap ingest --masks segmentation` run from
the command line on a small synthetic human (8 cameras at 640x480, frames 0-1: MediaPipe finds
the capsule body upright in 5 of the 7 fitted views, in the other two turned; none at lower
resolutions) with its true joints, and
the segmentation on one frame of the real uu recording. The detector's cases skip, with what to
install, where the ``pose`` extra is missing; so that they are checked there too, the missing
extra's one-line errors are run with MediaPipe hidden. The other bad input is in
tests/test_bad_input.py."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from types import SimpleNamespace

import numpy as np
import pytest

from data_tools.capture.load import load_capture
from data_tools.cli import main
from data_tools.detect.mediapipe_models import INSTALL, mediapipe_available
from data_tools.files.images import read_image, write_image
from data_tools.files.skeleton import read_skeleton
from data_tools.files.track import read_track
from data_tools.skeleton.arm_check import LOOSE_HULL
from tracking.human import human_template
from tracking.skeleton import Skeleton

NO_POSE = pytest.mark.skipif(not mediapipe_available(), reason=f"no MediaPipe: {INSTALL}")
HELD_OUT = "cam02"  # seen from the front, detected at frame 0; the other 7 views place every joint


@pytest.fixture(scope="module")
def human(tmp_path_factory):
    """The humanoid without its skeleton.json (its truth stays in ground_truth/joints.json)."""
    root = tmp_path_factory.mktemp("skeleton") / "cap"
    args = ["synth", "humanoid", str(root), "--frames", "0:2", "--cameras", "8"]
    assert main([*args, "--resolution", "640x480", "--quiet"]) == 0
    (root / "skeleton.json").unlink()
    return root


@pytest.fixture
def capture(human, tmp_path):
    copy = tmp_path / "cap"
    shutil.copytree(human, copy)
    return copy


@pytest.fixture(scope="module")
def keypoint_capture(human, tmp_path_factory):
    """The humanoid with the keypoints method's skeleton, ``HELD_OUT`` left out of the fit."""
    copy = tmp_path_factory.mktemp("keypoints") / "cap"
    shutil.copytree(human, copy)
    if mediapipe_available():
        assert main(["skeleton", str(copy), "--exclude", HELD_OUT]) == 0
    return copy


def joint_errors(capture, mirror: bool = False) -> tuple[np.ndarray, float]:
    """Per joint, metres from the truth at frame 0 (``mirror``: or from the truth with left
    and right exchanged, where that is nearer: the A-pose's capsule surface is the same turned
    half round, docs/skeleton.md); and the edge of the hull it was fitted to."""
    fitted = read_skeleton(capture / "skeleton.json")
    truth = read_track(capture / "ground_truth" / "joints.json")
    assert list(fitted.names) == list(truth.joints)
    edge = json.loads((capture / "skeleton_fit.json").read_text())["hull_edge_m"]
    at = truth.positions_of("000000")
    swap = [truth.joints.index({"l": "r", "r": "l"}.get(n[0], n[0]) + n[1:]) for n in truth.joints]
    errors = [np.linalg.norm(fitted.positions - at[order], axis=1) for order in (slice(None), swap)]
    return min(errors[: 1 + mirror], key=np.mean), edge


def one_line_error(capsys, command: str) -> str:
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(f"mvcap {command}: error: "), err
    return err[0]


def assert_picture(capture, cameras: int) -> None:
    """skeleton.png: a mosaic of every camera's view, drawn on (not the bare images)."""
    picture = read_image(capture / "skeleton.png")
    image = read_image(next((capture / "images" / "cam00").iterdir()))
    assert picture.ndim == 3 and picture.size >= cameras * image.size / 4


def test_the_hull_method_fits_the_human_and_keeps_an_old_skeleton_without_force(capture, capsys):
    (capture / "skeleton.json").write_text("precious")
    assert main(["skeleton", str(capture), "--method", "hull"]) == 1
    assert "skeleton.json: exists (--force replaces it)" in one_line_error(capsys, "skeleton")
    assert (capture / "skeleton.json").read_text() == "precious"
    assert not (capture / "skeleton.png").exists()

    assert main(["skeleton", str(capture), "--method", "hull", "--force"]) == 0
    assert "hull on 8 cameras" in capsys.readouterr().out
    error, edge = joint_errors(capture, mirror=True)
    # the template has the humanoid's proportions: measured 0.53 edges mean, 2.1 the worst
    assert error.mean() < edge and error.max() < 3 * edge, (error.round(3), edge)
    record = json.loads((capture / "skeleton_fit.json").read_text())
    assert record["method"] == "hull" and record["frame"] == "000000"
    assert record["up"] == [0.0, 0.0, 1.0] and len(record["cameras"]) == 8
    assert_picture(capture, 8)


def test_the_hull_method_finds_a_deep_crouch_of_real_motion(shared_data, tmp_path):
    """CMU 002_06 at its frame 403: squatting, the trunk bent 78 degrees over the thighs, the
    left arm hanging along it with the elbow bent, the shoulders rolled 30 degrees. The
    template's legs are short for subject 2 and its torso long: only the squatting start, the
    bent-arm start and the pose and proportions fitted in turn (the head unfolded) find it
    (docs/skeleton.md: 11.2 cm before them)."""
    clip = shared_data / "cmu-mocap" / "002_06.bvh"
    root = tmp_path / "crouch"
    argv = ["synth", "bvh", str(clip), str(root), "--start", "403", "--stop", "404"]
    assert main([*argv, "--cameras", "8", "--resolution", "640x480", "--quiet"]) == 0
    truth = read_track(root / "ground_truth" / "joints.json").positions_of("000403")
    (root / "skeleton.json").unlink()
    assert main(["skeleton", str(root), "--method", "hull"]) == 0
    error = np.linalg.norm(read_skeleton(root / "skeleton.json").positions - truth, axis=1)
    assert error.mean() < 0.012 and error.max() < 0.08, error.round(3)  # measured 0.55, 3.1 cm


def test_a_detector_skeleton_the_hull_refutes_gives_way_to_the_hull_method(
    capture, monkeypatch, capsys
):
    """Where the detector reads a body wrongly (as on a crouch it only finds turned, 31 cm
    off), a tight hull tells: the hull method's skeleton is taken, and the line says so. The
    detector is stood in for by one that returns the body turned 90 degrees about its up
    (its detections simulated, so that no detector runs)."""
    from data_tools.skeleton import keypoints
    from data_tools.synth.keypoints import simulate_keypoints

    truth = read_track(capture / "ground_truth" / "joints.json").positions_of("000000")
    turn = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    turned = (truth - truth[0]) @ turn.T + truth[0]
    template, _ = human_template()
    simulate_keypoints(capture)

    def triangulated(cameras, detections, **_):
        n = len(cameras)
        result = SimpleNamespace(
            inliers=np.ones((n, 33), bool), errors=np.zeros((n, 33)), swapped=[False] * n
        )
        return Skeleton(template.names, template.parents, turned), result

    monkeypatch.setattr(keypoints, "keypoint_skeleton", triangulated)
    assert main(["skeleton", str(capture)]) == 0
    assert "the hull method's skeleton taken" in capsys.readouterr().out
    record = json.loads((capture / "skeleton_fit.json").read_text())
    compared = record["hull_method"]
    assert compared["taken"] and compared["rms_m"] * 1.1 < compared["keypoints_rms_m"], compared
    error, edge = joint_errors(capture, mirror=True)
    assert error.mean() < edge, (error.round(3), edge)


def test_the_keypoints_put_the_hands_of_a_body_with_hands_where_the_hull_cannot(
    shared_data, tmp_path
):
    """A body whose hands reach 8 cm past the palm's centre (the joint), 12 views: fitted to
    the hull and the rims, the forearm reaches the fingertips (measured 38-39 cm against 30);
    the keypoints (simulated from the truth, no detector runs) put each hand back, at the
    length they measure over the frames (0.33 cm mean, 1.5 the worst joint). With 8 views the
    arm check moves the left arm 35 cm (docs/skeleton.md, known limits)."""
    from data_tools.synth.keypoints import simulate_keypoints

    clip = shared_data / "cmu-mocap" / "002_05.bvh"
    root = tmp_path / "hands"
    argv = ["synth", "bvh", str(clip), str(root), "--start", "331", "--stop", "337"]
    argv += ["--proportions", "hands=0.08", "--cameras", "12", "--resolution", "320x240"]
    assert main([*argv, "--quiet"]) == 0
    truth = read_track(root / "ground_truth" / "joints.json").positions_of("000331")
    (root / "skeleton.json").unlink()
    simulate_keypoints(root)
    assert main(["skeleton", str(root), "--method", "keypoints"]) == 0
    error = np.linalg.norm(read_skeleton(root / "skeleton.json").positions - truth, axis=1)
    changed = json.loads((root / "skeleton_fit.json").read_text())["extremities_from_keypoints"]
    assert set(changed) == {"l_hand", "r_hand"}, changed
    for bone in changed.values():
        assert bone["fitted_m"] - bone["keypoints_m"] > 0.05, changed
    assert error.mean() < 0.015 and error.max() < 0.03, error.round(3)


@NO_POSE
def test_the_keypoints_method_places_every_joint_near_the_truth(keypoint_capture):
    error, edge = joint_errors(keypoint_capture)
    # MediaPipe on capsule renderings: 5 of the 7 views find the person upright, cam04 and
    # cam05 (seen from behind) only turned; measured 0.38 edges mean (0.6 cm), 1.6 the worst
    # (a knee). Upright alone it was 1.7 edges mean and the knees 4-8.5 edges off.
    assert error.mean() < edge and error.max() < 4 * edge, (error.round(3), edge)
    record = json.loads((keypoint_capture / "skeleton_fit.json").read_text())
    assert record["views_found_turned"] == ["cam04", "cam05"], record["views_found_turned"]
    assert record["method"] == "keypoints" and record["excluded"] == [HELD_OUT]
    assert HELD_OUT not in record["cameras"] and len(record["cameras"]) == 7
    # 7 views of the capsule body: a tight hull, so the arms were checked on it
    assert 1.0 < record["hull_to_body"] < LOOSE_HULL and "arms_started_again" in record
    assert_picture(keypoint_capture, 8)


@NO_POSE
def test_eval_keypoints_scores_a_track_in_the_held_out_camera(keypoint_capture, tmp_path, capsys):
    """The true joints score a few pixels per joint; moved 20 cm across the held-out camera's
    view, each joint scores about the projected move more."""
    truth = json.loads((keypoint_capture / "ground_truth" / "joints.json").read_text())
    camera = load_capture(keypoint_capture).camera(HELD_OUT)
    across = 0.2 * camera.R[0]  # along the image's x axis
    medians = {}
    for name, offset in (("true", np.zeros(3)), ("moved", across)):
        out = tmp_path / name
        out.mkdir()
        track = json.loads(json.dumps(truth))
        for frame in track["frames"]:
            frame["positions"] = (np.array(frame["positions"]) + offset).tolist()
        (out / "track.json").write_text(json.dumps(track))
        argv = ["eval", str(out), "--keypoints", "--capture", str(keypoint_capture)]
        assert main(argv) == 0
        said = capsys.readouterr().out
        assert f"keypoints {HELD_OUT} (held out of the skeleton fit only): median over" in said
        result = json.loads((out / "eval_keypoints.json").read_text())
        assert result["frames"] == 2 and list(result["cameras"]) == [HELD_OUT]
        table = result["cameras"][HELD_OUT]
        assert list(table) == truth["joints"]
        medians[name] = {j: v["median_px"] for j, v in table.items() if v["frames"]}
        assert sorted(p.name for p in (out / "keypoints").iterdir()) == [
            f"{HELD_OUT}_000000.png",
            f"{HELD_OUT}_000001.png",
        ]
    scored = list(medians["true"])
    assert len(scored) >= 8, medians
    assert np.median(list(medians["true"].values())) < 15, medians  # measured 9.4 px
    uv, _ = camera.project(np.array([[0.0, 0.0, 1.0], [0.0, 0.0, 1.0] + across]))
    shift = np.linalg.norm(uv[1] - uv[0])
    for joint in scored:
        assert medians["moved"][joint] > 0.6 * shift, (joint, medians, shift)


@pytest.mark.parametrize(
    "argv",
    [
        ["eval", "{out}", "--keypoints", "cam01", "--capture", "{cap}"],
        ["ingest", "{cap}", "--masks", "segmentation", "--force"],
    ],
    ids=["eval", "ingest"],
)
def test_without_the_pose_extra_each_command_says_what_to_install(
    argv, capture, tmp_path, monkeypatch, capsys
):
    for name in ("mediapipe", "mediapipe.python", "mediapipe.python.solutions"):
        monkeypatch.setitem(sys.modules, name, None)
    out = tmp_path / "out"
    out.mkdir()
    shutil.copy(capture / "ground_truth" / "joints.json", out / "track.json")
    masks = sorted((capture / "masks").rglob("*.png"))
    before = [path.read_bytes() for path in masks]
    argv = [part.format(cap=capture, out=out) for part in argv]
    assert main(argv) == 1
    line = one_line_error(capsys, argv[0])
    assert "MediaPipe is not installed" in line and "make pose" in line
    assert not (capture / "skeleton.json").exists() and not (out / "eval_keypoints.json").exists()
    assert [path.read_bytes() for path in masks] == before


def test_without_the_pose_extra_the_keypoints_method_hands_over_to_the_hull_method(
    capture, monkeypatch
):
    """What `mvcap skeleton` falls back on (as a person found in one view does, above): the
    detector missing where no keypoints are stored."""
    from data_tools.detect.mediapipe_models import DetectorMissing
    from data_tools.skeleton.keypoints import stored_detections

    for name in ("mediapipe", "mediapipe.python", "mediapipe.python.solutions"):
        monkeypatch.setitem(sys.modules, name, None)
    loaded = load_capture(capture, with_skeleton=False)
    with pytest.raises(DetectorMissing, match="make pose"):
        stored_detections(loaded, list(loaded.frames[:1]))
    assert not (capture / "keypoints").exists()


@NO_POSE
def test_ingest_segmentation_masks_match_background_subtraction_on_the_uu_recording(
    tmp_path, shared_data, capsys
):
    """One frame of the real recording: the person-segmentation masks against those made with
    the empty-room plate (which also hold the chair the person sits on, so the IoU is the
    person's share of person and chair); a second ingest keeps the masks it finds."""
    for name in ("bg", "seg"):
        source = str(shared_data / "uu-4cam-seated")
        calibration = ["--calibration", "alt_calib_AIsvb/{cam}_config.xml", "--link"]
        assert main(["import-opencv", source, str(tmp_path / name), *calibration]) == 0
    frames = ["--start", "200", "--stop", "201", "--quiet"]
    assert main(["ingest", str(tmp_path / "bg"), *frames]) == 0
    assert main(["ingest", str(tmp_path / "seg"), "--masks", "segmentation", *frames]) == 0
    bg, seg = load_capture(tmp_path / "bg"), load_capture(tmp_path / "seg")
    assert list(seg.frames) == ["000200"] and seg.has_masks
    for cam in bg.camera_names:
        a, b = bg.mask(cam, "000200"), seg.mask(cam, "000200")
        assert (a & b).sum() / (a | b).sum() > 0.6, cam
        assert (b & ~a).sum() < 0.05 * b.sum(), cam  # the person lies inside person and chair
    masks = sorted((tmp_path / "seg" / "masks").rglob("*.png"))
    assert len(masks) == len(bg.camera_names)
    written = [(path.read_bytes(), path.stat().st_mtime_ns) for path in masks]
    assert main(["ingest", str(tmp_path / "seg"), "--masks", "segmentation", *frames]) == 0
    assert [(path.read_bytes(), path.stat().st_mtime_ns) for path in masks] == written
    capsys.readouterr()
    assert (
        main(["ingest", str(tmp_path / "seg"), "--masks", "segmentation", "--start", "9999"]) == 1
    )
    assert "9999" in one_line_error(capsys, "ingest")


@NO_POSE
def test_a_person_seen_in_one_view_falls_back_to_the_hull_method(capture):
    """The keypoints method never refuses where the hull method works: it fits by the hull
    and says why, in one line from the process (MediaPipe's own notes to file descriptor 2,
    some written by its threads, do not stand around it). Views left: cam02, and cam04 and
    cam05 with the person painted out (the room's grey: nobody, any way up)."""
    for path in [
        *(capture / "images" / "cam04").iterdir(),
        *(capture / "images" / "cam05").iterdir(),
    ]:
        image = read_image(path)
        grey = np.broadcast_to(np.median(image, axis=(0, 1)), image.shape)
        write_image(path, grey.astype(np.uint8))
    argv = ["skeleton", str(capture), "--exclude", "cam00,cam01,cam03,cam06,cam07"]
    result = subprocess.run(
        [sys.executable, "-m", "data_tools.cli", *argv], capture_output=True, text=True
    )
    lines = result.stdout.strip().splitlines()
    assert result.returncode == 0 and not result.stderr.strip(), result.stderr
    assert len(lines) == 1 and ", hull on 3 cameras" in lines[0], result.stdout
    said = "the hull method fitted it, not the keypoints: the pose detector found a person in 1"
    assert said in lines[0]
    record = json.loads((capture / "skeleton_fit.json").read_text())
    assert record["method"] == "hull" and "1 of 3 views" in record["keypoints_not_used"]
    error, edge = joint_errors(capture, mirror=True)
    assert error.mean() < 3 * edge, (error.round(3), edge)


def test_a_template_of_another_body_is_fitted_by_the_hull_method(tmp_path, capsys):
    """paper-cg's own skeleton (4 joints, no hips) as the template of the default method: the
    hull method fits it and the line says why (it stopped at 'no joint named l_hip')."""
    cap = tmp_path / "cap"
    synth = ["synth", "paper-cg", str(cap), "--frames", "0:1", "--cameras", "4"]
    assert main([*synth, "--resolution", "96x72", "--quiet"]) == 0
    template = tmp_path / "template.json"
    shutil.move(cap / "skeleton.json", template)
    capsys.readouterr()
    assert main(["skeleton", str(cap), "--template", str(template)]) == 0
    line = capsys.readouterr().out.strip()
    assert ", hull on 4 cameras" in line
    assert "the hull method fitted it, not the keypoints: --template" in line
    assert read_skeleton(cap / "skeleton.json").names == read_skeleton(template).names
