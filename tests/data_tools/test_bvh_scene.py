"""A capsule human driven by the shared CMU clips (BVH): reader, rig mapping, scene, capture."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from data_tools.capture.load import load_capture
from data_tools.cli import main
from data_tools.detect.mediapipe_models import INSTALL, PoseDetector, mediapipe_available
from data_tools.errors import CaptureError
from data_tools.files.bvh import read_bvh, write_bvh
from data_tools.synth.bvh_scene import (
    CONTACT_GAP,
    IMAGE_MARGIN,
    body_radii,
    clip_frames,
    make_bvh_scene,
    non_adjacent_pairs,
)
from data_tools.synth.humanoid import humanoid_skeleton
from data_tools.synth.measure import part_gap
from data_tools.synth.mocap import RIGS, MappedMotion, read_mocap, retarget
from data_tools.synth.render import BodyRenderer, Lighting
from data_tools.synth.scene import write_scene
from data_tools.synth.texture import FaceTexture
from tracking.kinematics import joint_positions, world_rotations
from tracking.skeleton import Skeleton

SHORT = "006_14.bvh"  # 239 frames, basketball
LONG = "002_05.bvh"  # 927 frames, punch/strike
EXACT = ["pelvis", "l_hip", "l_knee", "l_ankle", "r_hip", "r_knee", "r_ankle"]


@pytest.fixture(scope="module")
def clips(shared_data) -> Path:
    return shared_data / "cmu-mocap"


@pytest.fixture(scope="module")
def motion(clips):
    return read_mocap(clips / SHORT)


@pytest.fixture(scope="module")
def reference(motion):
    return retarget(motion)


def _fk(reference, motion, frame: int) -> np.ndarray:
    pose = reference.pose(motion, frame)
    return joint_positions(reference.skeleton, pose.root, pose.rotations)


def test_reader_positions_follow_the_offsets_chain(clips):
    bvh = read_bvh(clips / SHORT)
    assert len(bvh.names) == len(bvh.parents) == len(bvh.offsets) == bvh.positions.shape[1]
    np.testing.assert_allclose(bvh.offsets[0], [0.0, 105.214226, 0.000021])
    first = [0.257992, 3.547104, -0.011680, 174.721527, 77.856903, 173.636551]  # 006_14, frame 0
    np.testing.assert_allclose(bvh.positions[0, 0], bvh.offsets[0] + first[:3], atol=1e-9)
    root = Rotation.from_euler("ZYX", first[3:], degrees=True).as_matrix()
    np.testing.assert_allclose(bvh.rotations[0, 0], root, atol=1e-9)
    child = np.flatnonzero(bvh.parents >= 0)
    parent = bvh.parents[child]
    for t in (0, 1, 150):
        chain = np.einsum("nij,nj->ni", bvh.rotations[t, parent], bvh.offsets[child])
        np.testing.assert_allclose(
            bvh.positions[t, child] - bvh.positions[t, parent], chain, atol=1e-9
        )
    np.testing.assert_allclose(
        np.swapaxes(bvh.rotations[5], 1, 2) @ bvh.rotations[5],
        np.tile(np.eye(3), (len(child) + 1, 1, 1)),
        atol=1e-9,
    )
    eye = bvh.names.index("CC_Base_L_Eye End Site")
    np.testing.assert_array_equal(bvh.rotations[:, eye], bvh.rotations[:, bvh.parents[eye]])


def test_reader_takes_any_channel_order_and_translations_on_any_joint(tmp_path):
    (tmp_path / "m.bvh").write_text(
        "HIERARCHY\nROOT a\n{\n OFFSET 1 2 3\n CHANNELS 3 Xrotation Yrotation Zrotation\n"
        " JOINT b\n {\n  OFFSET 0 10 0\n  CHANNELS 4 Xposition Zrotation Yposition Xrotation\n"
        "  End Site\n  {\n   OFFSET 0 0 5\n  }\n }\n}\n"
        "MOTION\nFrames: 1\nFrame Time: 0.5\n90 0 0  2 90 3 0\n"
    )
    bvh = read_bvh(tmp_path / "m.bvh")
    assert bvh.names == ["a", "b", "b End Site"]
    a = Rotation.from_euler("x", 90, degrees=True).as_matrix()
    b = a @ Rotation.from_euler("z", 90, degrees=True).as_matrix()
    np.testing.assert_allclose(bvh.rotations[0], [a, b, b], atol=1e-12)
    np.testing.assert_allclose(bvh.positions[0, 1], [1, 2, 3] + a @ [2, 13, 0], atol=1e-12)
    np.testing.assert_allclose(bvh.positions[0, 2], bvh.positions[0, 1] + b @ [0, 0, 5], atol=1e-12)


def test_the_reference_rotations_give_the_identity_pose_at_the_reference(motion, reference):
    skeleton = reference.skeleton
    at_rest = MappedMotion(
        motion.rig,
        motion.frame_time,
        skeleton.positions[None],
        reference.reference_rotations[None],
    )
    pose = reference.pose(at_rest, 0)
    np.testing.assert_allclose(pose.rotations, np.tile(np.eye(3), (16, 1, 1)), atol=1e-12)
    np.testing.assert_allclose(
        joint_positions(skeleton, pose.root, pose.rotations), skeleton.positions, atol=1e-12
    )


def test_the_reference_is_a_t_pose_facing_minus_y(reference):
    skeleton = reference.skeleton
    x = {name: skeleton.positions[skeleton.index(name)] for name in skeleton.names}

    def direction(a, b):
        d = x[b] - x[a]
        return d / np.linalg.norm(d)

    np.testing.assert_allclose(direction("pelvis", "chest"), [0, 0, 1], atol=1e-9)
    np.testing.assert_allclose(direction("chest", "neck"), [0, 0, 1], atol=1e-9)
    for side, sign in (("l", 1), ("r", -1)):
        for a, b in (("shoulder", "elbow"), ("elbow", "hand")):
            np.testing.assert_allclose(
                direction(f"{side}_{a}", f"{side}_{b}"), [sign, 0, 0], atol=1e-9
            )
        for a, b in (("hip", "knee"), ("knee", "ankle")):
            np.testing.assert_allclose(
                direction(f"{side}_{a}", f"{side}_{b}"), [0, 0, -1], atol=1e-9
            )
    assert x["l_hip"][0] > 0.05 > -0.05 > x["r_hip"][0]
    assert x["head"][1] < x["neck"][1] - 0.03  # the face is to the front, -Y
    assert min(x["l_ankle"][2], x["r_ankle"][2]) == pytest.approx(0.0, abs=1e-12)


@pytest.mark.parametrize("clip", [SHORT, LONG])
def test_the_mapped_skeleton_is_the_humanoids_tree_with_plausible_bones(clips, clip):
    motion = read_mocap(clips / clip)
    skeleton = retarget(motion).skeleton
    humanoid = humanoid_skeleton()
    assert skeleton.names == humanoid.names
    np.testing.assert_array_equal(skeleton.parents, humanoid.parents)
    rest = skeleton.positions

    def length(a, b):
        return np.linalg.norm(rest[skeleton.index(a)] - rest[skeleton.index(b)])

    for side in "lr":
        assert 0.2 < length(f"{side}_shoulder", f"{side}_elbow") < 0.4
        assert 0.2 < length(f"{side}_elbow", f"{side}_hand") < 0.4
        assert 0.35 < length(f"{side}_hip", f"{side}_knee") < 0.6
        assert 0.35 < length(f"{side}_knee", f"{side}_ankle") < 0.6
    radii = dict(zip(skeleton.bone_names, body_radii(skeleton)))
    height = rest[:, 2].max() + radii["head"] - (rest[:, 2].min() - radii["l_ankle"])
    assert 1.4 < height < 2.0
    z = {name: motion.positions[:, skeleton.index(name), 2] for name in skeleton.names}
    standing = slice(1, 60)
    assert np.all(z["head"][standing] > z["pelvis"][standing] + 0.4)
    assert np.all(z["pelvis"][standing] > z["l_ankle"][standing] + 0.6)
    assert np.all(z["pelvis"][standing] > z["r_ankle"][standing] + 0.6)


@pytest.mark.parametrize("clip", [SHORT, LONG])
def test_the_body_follows_the_mocap_joints(clips, clip):
    """Pelvis and legs are exact (each bone hangs directly off the rig joint that turns it), as
    is each upper arm and forearm from its own start; the chest, neck, head and hands are off by
    what the rig joints between them bend (waist, neck, wrist: a few cm), and the shoulders,
    elbows and hands carry the chest's error."""
    motion = read_mocap(clips / clip)
    reference = retarget(motion)
    index = {name: j for j, name in enumerate(reference.skeleton.names)}
    exact = [index[n] for n in EXACT]
    for t in range(1, motion.n_frames, 7):
        fk = _fk(reference, motion, t)
        mocap = motion.positions[t]
        np.testing.assert_allclose(fk[exact], mocap[exact], atol=1e-9)
        for side in "lr":
            s, e = index[f"{side}_shoulder"], index[f"{side}_elbow"]
            np.testing.assert_allclose(fk[e] - fk[s], mocap[e] - mocap[s], atol=1e-9)
        assert np.linalg.norm(fk - mocap, axis=1).max() < 0.09


def test_an_unknown_rig_names_the_joints_it_needs(tmp_path):
    skeleton = humanoid_skeleton()
    write_bvh(
        tmp_path / "h.bvh", skeleton, skeleton.positions[:1], np.tile(np.eye(3), (1, 16, 1, 1)), 0.1
    )
    with pytest.raises(CaptureError) as caught:
        make_bvh_scene(tmp_path / "h.bvh", 0, None, 1)
    message = str(caught.value)
    assert "\n" not in message
    assert "unknown BVH rig" in message
    for rig in RIGS:
        for joint in rig.needs:
            assert joint in message


# A CMU-named rig (Hips, LeftUpLeg, ...) as (parent, position in metres, +Y up, facing +Z).
_CMU = {
    "Hips": (None, (0.0, 0.95, 0.0)),
    "LHipJoint": ("Hips", (0.05, 0.93, 0.0)),
    "LeftUpLeg": ("LHipJoint", (0.1, 0.9, 0.0)),
    "LeftLeg": ("LeftUpLeg", (0.1, 0.5, 0.0)),
    "LeftFoot": ("LeftLeg", (0.1, 0.08, 0.0)),
    "LeftToeBase": ("LeftFoot", (0.1, 0.02, 0.12)),
    "RHipJoint": ("Hips", (-0.05, 0.93, 0.0)),
    "RightUpLeg": ("RHipJoint", (-0.1, 0.9, 0.0)),
    "RightLeg": ("RightUpLeg", (-0.1, 0.5, 0.0)),
    "RightFoot": ("RightLeg", (-0.1, 0.08, 0.0)),
    "RightToeBase": ("RightFoot", (-0.1, 0.02, 0.12)),
    "LowerBack": ("Hips", (0.0, 1.0, 0.0)),
    "Spine": ("LowerBack", (0.0, 1.1, 0.0)),
    "Spine1": ("Spine", (0.0, 1.3, 0.0)),
    "Neck": ("Spine1", (0.0, 1.5, 0.0)),
    "Neck1": ("Neck", (0.0, 1.55, 0.0)),
    "Head": ("Neck1", (0.0, 1.6, 0.02)),
    "HeadTop": ("Head", (0.0, 1.8, 0.03)),
    "LeftShoulder": ("Spine1", (0.05, 1.45, 0.0)),
    "LeftArm": ("LeftShoulder", (0.18, 1.45, 0.0)),
    "LeftForeArm": ("LeftArm", (0.46, 1.45, 0.0)),
    "LeftHand": ("LeftForeArm", (0.72, 1.45, 0.0)),
    "LeftFingerBase": ("LeftHand", (0.8, 1.45, 0.0)),
    "LeftHandIndex1": ("LeftFingerBase", (0.84, 1.45, 0.0)),
    "RightShoulder": ("Spine1", (-0.05, 1.45, 0.0)),
    "RightArm": ("RightShoulder", (-0.18, 1.45, 0.0)),
    "RightForeArm": ("RightArm", (-0.46, 1.45, 0.0)),
    "RightHand": ("RightForeArm", (-0.72, 1.45, 0.0)),
    "RightFingerBase": ("RightHand", (-0.8, 1.45, 0.0)),
    "RightHandIndex1": ("RightFingerBase", (-0.84, 1.45, 0.0)),
}


def test_a_cmu_named_rig_maps_through_its_own_table(tmp_path):
    """A file in CMU's units (1/0.45 inch), +Y up, with the head's top as an End Site."""
    names = tuple(_CMU)
    unit = 0.0254 / 0.45
    skeleton = Skeleton(
        names,
        [names.index(p) if p else -1 for p, _ in _CMU.values()],
        np.array([position for _, position in _CMU.values()]) / unit,
    )
    rng = np.random.default_rng(3)
    n_frames = 4
    local = Rotation.from_rotvec(rng.normal(scale=0.3, size=(n_frames * len(names), 3)))
    local = local.as_matrix().reshape(n_frames, len(names), 3, 3)
    # CMU's hip joints have no degrees of freedom (the ASF's lhipjoint and rhipjoint)
    local[:, [names.index("LHipJoint"), names.index("RHipJoint")]] = np.eye(3)
    roots = skeleton.positions[0] + rng.normal(scale=2.0, size=(n_frames, 3))
    write_bvh(tmp_path / "cmu.bvh", skeleton, roots, local, 1 / 120)
    motion = read_mocap(tmp_path / "cmu.bvh")
    assert motion.rig.name == "CMU"
    axes = np.array([[1.0, 0, 0], [0, 0, -1.0], [0, 1.0, 0]])
    mapped = humanoid_skeleton()
    for t in range(n_frames):
        world = world_rotations(skeleton, local[t])
        file_joints = joint_positions(skeleton, roots[t], world)
        expected = unit * file_joints @ axes.T
        # write_bvh keeps 6 decimals of the angles and offsets
        np.testing.assert_allclose(
            motion.positions[t, mapped.index("l_ankle")],
            expected[names.index("LeftFoot")],
            atol=1e-6,
        )
        head = 0.5 * (expected[names.index("Head")] + expected[names.index("HeadTop")])
        np.testing.assert_allclose(motion.positions[t, mapped.index("head")], head, atol=1e-6)
    reference = retarget(motion)
    exact = [reference.skeleton.index(n) for n in EXACT]
    for t in range(n_frames):
        np.testing.assert_allclose(
            _fk(reference, motion, t)[exact], motion.positions[t, exact], atol=1e-9
        )


def test_frames_are_selected_by_start_stop_step_and_named_by_clip_frame(clips):
    assert clip_frames(239, 1, None, 3) == list(range(1, 239, 3))
    assert clip_frames(239, 10, 17, 3) == [10, 13, 16]
    for bad in ((0, 0, 1), (239, None, 1), (5, 300, 1), (-1, 10, 1), (1, 10, 0)):
        with pytest.raises(CaptureError, match="frames"):
            clip_frames(239, *bad)
    scene = make_bvh_scene(clips / SHORT, 60, 67, 3, n_cameras=4, resolution=(160, 120))
    assert scene.frame_ids == ["000060", "000063", "000066"]
    assert scene.notes["clip_frame_numbers"] == [60, 63, 66]
    assert scene.notes["fps"] == pytest.approx(20.0)
    # capture.json declares the clip's rate: frame ids are clip frames, 3 / 60 s apart
    assert scene.fps == pytest.approx(60.0) and scene.select(slice(1, None)).fps == scene.fps
    assert scene.notes["clip"] == "006_14.bvh"


def test_contacts_are_noted_per_frame(clips):
    scene = make_bvh_scene(clips / SHORT, 55, 80, 4, n_cameras=4, resolution=(160, 120))
    bones = scene.body.skeleton.bone_names
    pairs = non_adjacent_pairs(scene.body.skeleton)
    assert len(pairs) == 17
    for a, b in pairs:
        assert "hand" in bones[a] + bones[b]
        assert not set(scene.body.skeleton.bones[a]) & set(scene.body.skeleton.bones[b])
    for frame, pose in zip(scene.frame_ids, scene.poses):
        near = [
            [bones[a], bones[b]] for a, b in pairs if part_gap(scene.body, pose, a, b) < CONTACT_GAP
        ]
        assert scene.notes["contacts"][frame] == near
    assert scene.notes["contact_frames"]  # the left hand dribbles against the torso here


def test_every_camera_sees_the_whole_motion_with_a_margin(clips):
    scene = make_bvh_scene(clips / SHORT, 1, None, 6, n_cameras=15, resolution=(320, 240))
    body = scene.body
    for cam in scene.cameras:
        for pose in scene.poses:
            for (a, b), r in zip(body.posed_segments(pose), body.radii):
                ends = np.array([a, b])
                depth = cam.to_camera(ends)[:, 2]
                uv, _ = cam.project(ends)
                reach = cam.K[0, 0] * r / (depth - r)
                assert np.all(uv - reach[:, None] >= IMAGE_MARGIN * np.array([320, 240]))
                assert np.all(uv + reach[:, None] <= (1 - IMAGE_MARGIN) * np.array([320, 240]))


def test_a_tiny_render_is_a_capture_with_the_body_in_every_mask(clips, tmp_path):
    scene = make_bvh_scene(clips / SHORT, 60, 64, 3, n_cameras=4, resolution=(160, 120))
    write_scene(scene, tmp_path / "cap")
    capture = load_capture(tmp_path / "cap")
    assert capture.frames == ("000060", "000063")
    for cam in capture.cameras:
        for frame in capture.frames:
            mask = cv2.imread(str(capture.mask_paths[cam.name][frame]), cv2.IMREAD_GRAYSCALE) > 0
            assert mask.sum() > 100
            assert not (mask[0].any() or mask[-1].any() or mask[:, 0].any() or mask[:, -1].any())


def test_mvcap_synth_bvh_names_frames_by_clip_frame_and_refuses_a_bad_window(
    clips, tmp_path, capsys
):
    out = tmp_path / "cap"
    argv = ["synth", "bvh", str(clips / SHORT), str(out), "--cameras", "3"]
    argv += ["--resolution", "64x48", "--start", "30", "--stop", "36", "--quiet"]
    assert main(argv) == 0
    assert load_capture(out).frames == ("000030", "000033")
    assert main(["synth", "bvh", str(clips / SHORT), str(tmp_path / "other"), "--stop", "999"]) == 1
    assert "need 0 <= start < stop <= 239" in capsys.readouterr().err


def test_the_head_has_a_face_on_the_side_the_body_faces(clips):
    scene = make_bvh_scene(clips / SHORT, 12, 13, 1, n_cameras=2, resolution=(32, 24))
    body, head = scene.body, scene.body.skeleton.bone_names.index("head")
    face = body.textures[head]
    assert isinstance(face, FaceTexture)
    r, c = face.radius, face.centre
    left = np.cross(face.up, face.forward)
    points = np.array(
        [
            c + r * face.forward,  # the middle of the face
            c + r * np.array([0.35 * left + 0.15 * face.up + 0.93 * face.forward]).ravel(),
            c - r * face.forward,  # the back of the head
        ]
    )
    skin, eye, hair = face.albedo(points)
    assert skin[0] > 0.6 and skin[0] > skin[2], skin
    assert eye.max() < 0.35 and hair.max() < 0.4, (eye, hair)
    others = [t for b, t in enumerate(body.textures) if b != head]
    assert not any(isinstance(t, FaceTexture) for t in others)


@pytest.mark.skipif(not mediapipe_available(), reason=f"no MediaPipe: {INSTALL}")
def test_a_person_detector_takes_the_capsule_body_for_a_person(clips):
    """MediaPipe Pose finds people by their face: on a capsule body without one it found
    nobody in any of 12 views of this frame (docs/skeleton.md)."""
    scene = make_bvh_scene(clips / SHORT, 12, 13, 1, n_cameras=6, resolution=(320, 240))
    views = BodyRenderer(scene.body).render(
        scene.poses[0], scene.cameras, Lighting(), np.random.default_rng(0)
    )
    with PoseDetector() as detector:
        found = [(detector.detect(rgb)[1] >= 0.5).sum() for rgb, _ in views]
    assert sum(n >= 20 for n in found) >= 2, found
